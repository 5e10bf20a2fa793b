"""The onset of a metric leaving its tolerance along a sweep coordinate."""

from __future__ import annotations

from carsim.sweep.onset import onsets

M = "kinematic_vs_single_track_max_trajectory_distance"


def row(car: str, ay: float, dist: float | None, status: str = "ok") -> dict:
    return {"car.preset": car, "ay_over_mu_g": ay, M: dist, "status": status}


def test_the_onset_is_bracketed_per_group_by_the_first_run_beyond() -> None:
    rows = [row("a", 0.4, 0.015), row("a", 0.1, 0.001), row("a", 0.6, 0.03),
            row("a", 0.5, 0.019), row("a", 0.8, 0.01),  # back within after leaving: ignored
            row("b", 0.2, 0.05), row("b", 0.3, 0.2),
            row("c", 0.2, 0.001), row("c", 0.9, None, "failed"),
            row("d", 0.2, 0.001), row("d", 0.4, 0.002),
            # another plant failed, the compared pair's metric is there: not beyond
            row("e", 0.2, 0.001), row("e", 0.5, 0.003, "failed"), row("e", 0.7, 0.05)]
    got = {o.group[0][1]: o for o in onsets(rows, M, 0.02, by=("car.preset",))}
    assert (got["a"].within, got["a"].beyond, got["a"].runs) == (0.5, 0.6, 5)
    assert (got["b"].within, got["b"].beyond) == (None, 0.2)
    assert (got["c"].within, got["c"].beyond) == (0.2, 0.9)  # no metric: beyond
    assert (got["d"].within, got["d"].beyond) == (0.4, None)
    assert (got["e"].within, got["e"].beyond) == (0.5, 0.7)
    assert got["a"].describe() == "0.5–0.6 μg"
    assert got["b"].describe().startswith("below 0.2")
    assert got["d"].describe().startswith("not within the sweep")


def test_rows_without_the_coordinate_are_left_out() -> None:
    rows = [row("a", 0.1, 0.001), {"car.preset": "a", M: 1.0, "status": "ok"}]
    (only,) = onsets(rows, M, 0.02, by=("car.preset",))
    assert only.runs == 1 and only.beyond is None
