"""The Trajectory record: derived signals, and a CSV that reads back bit for bit."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import carsim.trajectory as trajectory_module
from carsim.events import PolicyEvent

#: Steering limit of the hand-built runs [rad]: 1 keeps the hand computations readable.
M = 1.0
#: w with tanh(w) = 1/2 exactly in real numbers; floats give it to a few ulps.
W_HALF = math.atanh(0.5)
#: Tolerance of values that pass through tanh/cosh of W_HALF: a few ulps.
TANH_RTOL = 1e-15


@pytest.fixture
def traj(make_trajectory):
    """Three instants with values chosen so every derived signal is known by hand."""
    return make_trajectory(
        t=[0.0, 0.01, 0.02],
        xy=[[3.0, 4.0], [1.0, 1.0], [-2.0, 0.5]],
        ref_xy=[[0.0, 0.0], [1.0, 1.0], [1.0, 4.5]],
        theta=[0.0, 3.5, 7.0],  # unwrapped: past pi and 2 pi
        psi=[0.1, -0.2, 0.3],
        compensator=[[0.4, 0.0, 0.0], [0.5, 0.1, W_HALF], [-0.3, -0.2, -W_HALF]],
        inputs=[[1.0, 2.0], [0.0, 4.0], [-1.0, -8.0]],
        M=M, signals={"lateral_slip": [0.0, 1e-3, -2e-3]},
        events=(PolicyEvent(0.01, "coast_start", "u1 small"),),
    )


def test_state_columns(traj) -> None:
    assert traj.x.tolist() == [3.0, 1.0, -2.0]
    assert traj.y.tolist() == [4.0, 1.0, 0.5]
    assert traj.theta.tolist() == [0.0, 3.5, 7.0]
    assert traj.psi.tolist() == [0.1, -0.2, 0.3]
    assert traj.u1.tolist() == [0.4, 0.5, -0.3]


def test_error_and_its_norm(traj) -> None:
    assert traj.error.tolist() == [[3.0, 4.0], [0.0, 0.0], [-3.0, -4.0]]
    assert traj.error_norm.tolist() == [5.0, 0.0, 5.0]


def test_commanded_steering_and_rate(traj) -> None:
    # psi_cmd = M tanh(w): 0, M/2, -M/2; u2 = M sech^2(w) mu2 with sech^2 = 1 - tanh^2 = 3/4.
    np.testing.assert_allclose(traj.psi_command, [0.0, 0.5, -0.5], rtol=TANH_RTOL, atol=0)
    np.testing.assert_allclose(traj.u2, [2.0, 3.0, -6.0], rtol=TANH_RTOL, atol=0)


def test_columns_carry_every_signal_in_a_fixed_order(traj) -> None:
    cols = traj.columns()
    assert list(cols)[:5] == ["t", "x", "y", "theta", "psi"]
    assert list(cols)[-1] == "lateral_slip"
    assert cols["e_norm"].tolist() == [5.0, 0.0, 5.0]
    assert cols["mu2"].tolist() == [2.0, 4.0, -8.0]
    assert all(len(v) == 3 for v in cols.values())


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(v) for v in row] for row in rows[1:]])


def test_csv_round_trip_is_exact(make_trajectory, tmp_path: Path) -> None:
    """repr floats: every value (ulps, subnormals, -0.0, huge and tiny) reads back the same."""
    awkward = [0.1 + 0.2, 1.0 / 3.0, -0.0, 5e-324, 1.7976931348623157e308, -1e-300]
    n = len(awkward)
    tr = make_trajectory(t=np.arange(n) * 0.01, xy=np.column_stack([awkward, awkward[::-1]]),
                         ref_xy=np.full((n, 2), math.pi), theta=np.linspace(-7.0, 7.0, n),
                         psi=np.full(n, math.e / 10), signals={"speed": awkward})
    path = tr.write_csv(tmp_path / "run.csv")
    header, data = _read_csv(path)
    cols = tr.columns()
    assert header == list(cols)
    for i, name in enumerate(header):
        expected = np.asarray(cols[name], dtype=float)
        if name == "t":  # times are written to the nanosecond (no float noise)
            expected = np.round(expected, 9)
        assert np.array_equal(data[:, i], expected), name
        assert np.array_equal(np.signbit(data[:, i]), np.signbit(expected)), name  # -0.0


def test_csv_times_have_no_float_noise(make_trajectory, tmp_path: Path) -> None:
    t = np.arange(10001) * 0.01  # the control grid of a 100 s run at 100 Hz
    assert repr(float(t[9999])) == "99.99000000000001"  # the noise the file must not show
    tr = make_trajectory(t=t, xy=np.zeros((len(t), 2)))
    lines = (tr.write_csv(tmp_path / "run.csv")).read_text().splitlines()
    assert lines[10000].split(",")[0] == "99.99" and lines[10001].split(",")[0] == "100.0"


def test_every_column_has_a_unit(make_trajectory) -> None:
    from carsim.physics import MujocoPlant
    from carsim.trajectory import COLUMN_UNITS

    tr = make_trajectory(t=[0.0], xy=[[0.0, 0.0]], signals=MujocoPlant().diagnostics())
    assert set(tr.columns()) <= set(COLUMN_UNITS)


def test_csv_writes_nan_as_nan(make_trajectory, tmp_path: Path) -> None:
    tr = make_trajectory(t=[0.0, 0.01], xy=[[0.0, 0.0], [1.0, 1.0]],
                         signals={"lateral_slip": [math.nan, 1.0]})
    header, data = _read_csv(tr.write_csv(tmp_path / "run.csv"))
    col = data[:, header.index("lateral_slip")]
    assert math.isnan(col[0]) and col[1] == 1.0


def test_csv_keeps_infinities(make_trajectory, tmp_path: Path) -> None:
    tr = make_trajectory(t=[0.0, 0.01], xy=[[0.0, 0.0], [1.0, 1.0]],
                         signals={"speed": [math.inf, -math.inf]})
    header, data = _read_csv(tr.write_csv(tmp_path / "run.csv"))
    assert data[:, header.index("speed")].tolist() == [math.inf, -math.inf]


class _Interrupted:
    """A csv writer that writes the header, then is interrupted (Ctrl-C) mid-file."""

    def __init__(self, fh) -> None:
        self.fh = fh

    def writerow(self, row) -> None:
        self.fh.write(",".join(row) + "\n")

    def writerows(self, rows) -> None:
        self.fh.write("1.0,2.0,")
        raise KeyboardInterrupt


def test_interrupted_csv_write_leaves_the_previous_file(traj, tmp_path: Path,
                                                        monkeypatch) -> None:
    path = tmp_path / "run.csv"
    traj.write_csv(path)
    before = path.read_bytes()
    monkeypatch.setattr(trajectory_module.csv, "writer", _Interrupted)
    with pytest.raises(KeyboardInterrupt):
        traj.write_csv(path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]
