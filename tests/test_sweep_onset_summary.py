"""summary.md states the onset of departure of every compared pair of a speed sweep."""

from __future__ import annotations

from carsim.sweep.spec import parse_sweep
from carsim.sweep.summary import onset_lines

M = "kinematic_vs_single_track_max_trajectory_distance"


def test_the_onset_is_stated_per_pair_tolerance_and_group() -> None:
    spec = parse_sweep({"name": "d", "base": "circle", "plant": ["kinematic", "single_track"],
                        "axes": {"speed_scale": [1.0, 2.0, 3.0],
                                 "car.preset": ["paper", "f1tenth"]}})
    rows = [{"car.preset": car, "ay_over_mu_g": ay, M: d, "status": "ok"}
            for car, pts in (("paper", ((0.1, 0.001), (0.4, 0.03), (0.9, 0.2))),
                             ("f1tenth", ((0.1, 0.05), (0.4, 0.06), (0.9, 0.07))))
            for ay, d in pts]
    lines = onset_lines(spec, rows)
    assert "- ideal model vs single-track car, 2 cm, car = paper: 0.1–0.4 μg." in lines
    assert "- ideal model vs single-track car, 10 cm, car = paper: 0.4–0.9 μg." in lines
    assert any("10 cm, car = f1tenth: not within the sweep" in line for line in lines)
    assert any("2 cm, car = f1tenth: below 0.1 μg" in line for line in lines)


def test_no_onset_without_a_speed_axis() -> None:
    spec = parse_sweep({"name": "d", "base": "circle", "axes": {"physics.latency": [0.0]}})
    assert onset_lines(spec, [{"max_trajectory_distance": 1.0, "status": "ok"}]) == []


def test_a_boundary_sweeps_onsets_say_they_come_from_its_evaluated_runs_only() -> None:
    doc = {"name": "d", "base": "circle", "plant": ["kinematic", "single_track"],
           "axes": {"speed_scale": [1.0, 2.0, 3.0]}, "mode": "boundary",
           "predicate": {"metric": M, "below": 0.02},
           "boundary": {"axes": ["speed_scale"], "coarse": {"speed_scale": 2}}}
    rows = [{"ay_over_mu_g": ay, M: d, "status": "ok"} for ay, d in ((0.1, 0.001), (0.9, 0.2))]
    lines = onset_lines(parse_sweep(doc), rows)
    assert lines[0].startswith("From the evaluated runs only")
    assert "- ideal model vs single-track car, 2 cm: 0.1–0.9 μg." in lines
    grid = {k: v for k, v in doc.items() if k not in ("mode", "predicate", "boundary")}
    assert not onset_lines(parse_sweep(grid), rows)[0].startswith("From")
