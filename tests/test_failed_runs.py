"""A failed run still tells its story: its log up to the failure, in a report, and rc 3."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from carsim import cli
from carsim.errors import ControllerSingularityError, SimulationError
from carsim.experiment import RunFailedError, run_scenario
from carsim.kinematic_plant import KinematicPlant
from carsim.report import write_report
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_toml
from carsim.simulate import PARTIAL_ATTRIBUTE, run_sampled

#: The paper's parking start turned by 0.3 rad: the steering saturates and the controller's
#: decoupling matrix becomes singular at t = 1.57 s (continuous), about the same sampled.
SINGULAR_PARKING = ('base = "parking"\nname = "bad_parking"\nhorizon = 20.0\n'
                    "[initial]\ntheta = 0.3\n")
#: Time at which the failing plant below raises [s].
FAIL_AT = 0.5


class FailingPlant(KinematicPlant):
    """The ideal plant, which reports a diverged simulation at t = FAIL_AT."""

    def reset(self, initial, u1):  # noqa: ANN001, ANN201
        self._t = 0.0
        return super().reset(initial, u1)

    def advance(self, cmd, duration):  # noqa: ANN001, ANN201
        self._t += duration
        if self._t > FAIL_AT + 1e-9:
            raise SimulationError(self._t, "test plant diverged")
        return super().advance(cmd, duration)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_the_sampled_loop_hands_back_its_log_up_to_the_failure() -> None:
    sc = get_scenario("lane_change").with_(horizon=2.0)
    with pytest.raises(SimulationError) as info:
        run_sampled(sc.controller(), FailingPlant(sc.params), sc.initial, sc.u1, sc.p1,
                    sc.horizon, sc.control_period, "kinematic-sampled")
    partial = getattr(info.value, PARTIAL_ATTRIBUTE)
    assert partial.t[-1] == pytest.approx(FAIL_AT)  # the advance from there raised
    assert len(partial.t) == len(partial.state) == len(partial.inputs)
    assert np.all(np.isfinite(partial.state))
    full = run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                       sc.horizon, sc.control_period, "kinematic-sampled")
    n = len(partial.t)
    np.testing.assert_array_equal(partial.state, full.state[:n])  # the same run, cut short


@pytest.mark.slow
def test_a_failed_physics_run_names_its_plant_and_keeps_the_other_runs() -> None:
    sc = get_scenario("lane_change").with_(horizon=2.0)
    with pytest.raises(RunFailedError) as info:
        run_scenario(sc, "both", physics_factory=lambda s: FailingPlant(s.params),
                     keep_partial=True)
    result = info.value.result
    assert result.status == "failed" and result.failure.plant == "physics"
    assert isinstance(info.value.__cause__, SimulationError)
    assert set(result.runs) == {"kinematic-continuous", "kinematic-sampled", "physics"}
    assert len(result.runs["physics"].t) < len(result.runs["kinematic-sampled"].t)
    assert "kinematic_rms_error" in result.metrics and "physics_rms_error" not in result.metrics


def test_without_keep_partial_the_original_error_is_raised_bare() -> None:
    sc = get_scenario("lane_change").with_(horizon=2.0)
    with pytest.raises(SimulationError) as info:
        run_scenario(sc, "both", physics_factory=lambda s: FailingPlant(s.params))
    assert not hasattr(info.value, PARTIAL_ATTRIBUTE)  # no log travels with it (batch pickles)


@pytest.mark.slow
def test_a_failed_run_writes_its_report(tmp_path: Path) -> None:
    sc = scenario_from_toml(SINGULAR_PARKING)
    with pytest.raises(RunFailedError) as info:
        run_scenario(sc, "both", keep_partial=True)
    result = info.value.result
    videos: list[Path] = []
    write_report(result, tmp_path / "rep", video=videos.append)
    doc = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    f = doc["failure"]
    assert doc["status"] == "failed" and doc["checks"] == []
    assert f["plant"] == "kinematic-continuous" and f["class"] == "ControllerSingularityError"
    assert f["cause"] == "steering_limit" and 1.0 < f["t"] < 2.0
    assert set(f["state"]) == {"x", "y", "theta", "psi", "u1", "p1"}
    rows = _rows(tmp_path / "rep" / "continuous.csv")
    assert len(rows) == doc["samples"]["kinematic-continuous"] > 100
    assert float(rows[-1]["t"]) == pytest.approx(f["t"], abs=sc.control_period)
    assert (tmp_path / "rep" / "paper_panels.png").stat().st_size > 10_000
    assert videos == [] and not (tmp_path / "rep" / "video.mp4").exists()


@pytest.mark.slow
def test_the_cli_reports_a_failed_run_with_exit_status_3(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SINGULAR_PARKING)
    out = tmp_path / "rep"
    assert cli.main(["run", str(bad), "--no-video", "--out", str(out)]) == cli.EXIT_RUN_FAILED
    captured = capsys.readouterr()
    assert "kinematic-continuous run failed" in captured.err
    assert "run FAILED" in captured.out
    assert json.loads((out / "metrics.json").read_text())["status"] == "failed"


def test_a_singular_sampled_run_keeps_the_failing_instant() -> None:
    sc = scenario_from_toml(SINGULAR_PARKING)
    with pytest.raises(ControllerSingularityError) as info:
        run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                    sc.horizon, sc.control_period, "kinematic-sampled")
    partial = getattr(info.value, PARTIAL_ATTRIBUTE)
    assert partial.t[-1] == pytest.approx(info.value.t)
    assert np.isnan(partial.inputs[-1]).all()  # the controller had no answer there
    assert np.all(np.isfinite(partial.inputs[:-1]))


@pytest.mark.slow
def test_validate_exits_3_when_a_run_fails(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SINGULAR_PARKING)
    assert cli.main(["validate", str(bad)]) == cli.EXIT_RUN_FAILED
    assert "run failed" in capsys.readouterr().err


@pytest.mark.parametrize("command", [["run", "--help"], ["validate", "--help"], ["--help"]])
def test_exit_statuses_are_in_the_help(command: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as info:
        cli.main(command)
    assert info.value.code == 0
    text = capsys.readouterr().out
    for code, meaning in ((0, "passed"), (1, "a check failed"), (2, "bad input"),
                          (3, "a run failed")):
        assert f"  {code}    {meaning}" in text
