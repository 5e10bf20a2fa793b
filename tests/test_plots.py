"""The report's figures: they build from runs, every panel is labelled, files appear whole."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from carsim.plots import STYLES, difference_panels, paper_panels, save_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Low resolution for the file tests: the bytes matter, not the picture.
TEST_DPI = 20


@pytest.fixture
def runs(make_trajectory):
    """The three runs of a report on one short grid, slightly apart."""
    t = np.linspace(0.0, 2.0, 9)
    ref = np.column_stack([t, 0.5 * t])
    out = []
    for k, label in enumerate(STYLES):
        xy = ref + 0.01 * (k + 1) * np.column_stack([np.sin(t), np.cos(t)])
        out.append(make_trajectory(t, xy, ref, label=label, psi=0.1 * np.sin(t),
                                   compensator=np.column_stack([0.5 + 0 * t, 0 * t, t / 4]),
                                   inputs=np.column_stack([0 * t, np.cos(t)]),
                                   signals={"lateral_slip": 1e-3 * t, "speed": 0.5 + 1e-3 * t}))
    return out


@pytest.fixture(autouse=True)
def no_figures_left_open():
    yield
    assert plt.get_fignums() == [], "a figure was left open"
    plt.close("all")


def test_paper_panels_label_every_axis_and_name_every_run(runs) -> None:
    fig = paper_panels(runs, "circle: test")
    try:
        assert fig.get_suptitle() == "circle: test"
        assert len(fig.axes) == 8  # x, y, e_x, e_y, path, psi, u1, u2: one quantity per axis
        for ax in fig.axes:
            assert ax.get_xlabel() and ax.get_ylabel() and ax.get_title(), ax
            assert "[" in ax.get_ylabel() and "[" in ax.get_xlabel(), f"{ax.get_title()}: unit"
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == ["reference", *(STYLES[r.label]["label"] for r in runs), "start"]
    finally:
        plt.close(fig)


def test_paper_panels_plot_the_runs_data(runs) -> None:
    fig = paper_panels(runs[-1:], "t")
    try:
        ax_x = fig.axes[0]
        ydata = [line.get_ydata() for line in ax_x.get_lines()]
        assert any(np.array_equal(y, runs[-1].x) for y in ydata)
        assert any(np.array_equal(y, runs[-1].reference[:, 0, 0]) for y in ydata)
    finally:
        plt.close(fig)

@pytest.mark.slow

def test_paper_panels_mark_goal_and_waypoints_and_fit_the_path(runs) -> None:
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 1.0]])
    fig = paper_panels(runs, "t", goal=(2.0, 1.0), waypoints=waypoints)
    try:
        path = next(ax for ax in fig.axes if ax.get_title() == "path in the plane")
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels[-2:] == ["goal", "waypoints"]
        lines = {line.get_label(): line for line in path.get_lines()}
        assert list(lines["goal"].get_xydata()[0]) == [2.0, 1.0]
        assert np.array_equal(lines["waypoints"].get_xydata(), waypoints)
        # equal scales on an axes box fitted to the data: the x range is the data's, not
        # stretched to the width of the panel
        fig.canvas.draw()
        x0, x1 = path.get_xlim()
        xs = np.concatenate([r.x for r in runs])
        assert x1 - x0 < 1.2 * (xs.max() - xs.min()) + 0.1
    finally:
        plt.close(fig)


def test_paper_panels_need_a_run() -> None:
    with pytest.raises(ValueError, match="at least one run"):
        paper_panels([], "nothing")


def test_difference_panels_are_labelled(runs) -> None:
    kin, phys = runs[1], runs[2]
    fig = difference_panels(phys, kin, "diff")
    try:
        assert len(fig.axes) == 6
        for ax in fig.axes:
            # one quantity per axis: its name and unit on the axis itself, no shared legend
            assert ax.get_xlabel() == "t [s]" and ax.get_title(), ax
            assert "[" in ax.get_ylabel() and ax.get_ylabel().endswith("]"), ax.get_ylabel()
        units = [ax.get_ylabel().rsplit("[", 1)[1] for ax in fig.axes]
        assert units == ["mm]", "mm]", "mm/s]", "mm/s]", "deg]", "mrad]"]
        # the distance panel is |p_phys - p_kin| in mm
        dist = fig.axes[1].get_lines()[0].get_ydata()
        np.testing.assert_allclose(dist, 1000.0 * 0.01 * np.hypot(np.sin(phys.t),
                                                                   np.cos(phys.t)), rtol=1e-12)
        # the steering panel shows both cars' steering angle in degrees
        psi_lines = fig.axes[4].get_lines()
        assert np.array_equal(psi_lines[1].get_ydata(), np.degrees(phys.psi))
    finally:
        plt.close(fig)


def _limit_lines(ax) -> list[float]:
    return sorted(float(line.get_ydata()[0]) for line in ax.get_lines()
                  if line.get_linestyle() == "--" and len(set(line.get_ydata())) == 1)


def test_both_figures_draw_the_steering_limit(runs) -> None:
    M = runs[0].M
    for fig in (paper_panels(runs, "t"), difference_panels(runs[2], runs[1], "d")):
        try:
            steering = [ax for ax in fig.axes if ax.get_ylabel().startswith("steering angle")]
            assert len(steering) == 1
            assert _limit_lines(steering[0]) == pytest.approx([-np.degrees(M), np.degrees(M)])
            lo, hi = steering[0].get_ylim()
            assert lo < -np.degrees(M) and hi > np.degrees(M)  # the limit is in view
        finally:
            plt.close(fig)


def test_steering_panels_zoom_on_where_the_steering_moves(make_trajectory) -> None:
    t = np.linspace(0.0, 100.0, 1001)
    psi = np.where(t < 20.0, 0.3 * np.sin(np.pi * t / 20.0), 0.0)  # still after t = 20 s
    xy = np.column_stack([t, 0 * t])
    kin = make_trajectory(t, xy, xy, label="kinematic-sampled", psi=psi)
    phys = make_trajectory(t, xy + 1e-3, xy, label="physics", psi=psi)
    fig = difference_panels(phys, kin, "d")
    try:
        lo, hi = fig.axes[4].get_xlim()
        # settled (within 2 % of its excursion) just before 20 s, plus 5 % of the run
        assert lo == 0.0 and 20.0 <= hi <= 25.0 + 1e-9
        assert fig.axes[0].get_xlim() == (0.0, 100.0)
    finally:
        plt.close(fig)


def test_difference_panels_need_the_same_grid(runs, make_trajectory) -> None:
    other = make_trajectory(runs[0].t + 0.5, runs[0].state[:, :2])
    with pytest.raises(ValueError, match="same time grid"):
        difference_panels(runs[2], other, "x")

@pytest.mark.slow

def test_save_figure_writes_a_png_and_closes_the_figure(runs, tmp_path: Path) -> None:
    path = save_figure(difference_panels(runs[2], runs[1], "d"), tmp_path / "d.png",
                       dpi=TEST_DPI)
    assert path == tmp_path / "d.png"
    assert path.read_bytes().startswith(PNG_MAGIC)
    assert list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("exc", [RuntimeError("renderer failed"), KeyboardInterrupt()],
                         ids=["error", "keyboard_interrupt"])
def test_failed_save_keeps_the_previous_file(runs, tmp_path: Path, monkeypatch,
                                             exc: BaseException) -> None:
    path = tmp_path / "d.png"
    path.write_bytes(b"previous")
    fig = difference_panels(runs[2], runs[1], "d")

    def fail(target, **kw) -> None:
        Path(target).write_bytes(PNG_MAGIC + b"half")
        raise exc

    monkeypatch.setattr(fig, "savefig", fail)
    with pytest.raises(type(exc)):
        save_figure(fig, path, dpi=TEST_DPI)
    assert path.read_bytes() == b"previous"
    assert list(tmp_path.iterdir()) == [path]
