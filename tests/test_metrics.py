"""Metrics on small hand-built runs whose answers are worked out by hand in the comments."""

from __future__ import annotations

import math

import pytest

from carsim.metrics import (
    Metric,
    agreement_metrics,
    check_tolerances,
    physics_metrics,
    sampling_metrics,
    tracking_metrics,
)

#: Results that go through a square root or a mean: a few ulps.
RTOL = 1e-15

T4 = [0.0, 1.0, 2.0, 3.0]


def _by_name(metrics: list[Metric]) -> dict[str, float]:
    return {m.name: m.value for m in metrics}


@pytest.fixture
def run(make_trajectory):
    """Errors (3, 4), (0, 0), (0, 3), (1, 0): norms 5, 0, 3, 1; ends at (5, 5)."""
    return make_trajectory(T4, xy=[[3.0, 4.0], [1.0, 1.0], [2.0, 5.0], [5.0, 5.0]],
                           ref_xy=[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [4.0, 5.0]])


def test_tracking_metrics(run) -> None:
    m = _by_name(tracking_metrics(run, "physics", steady_window=1.0, goal=(2.0, 1.0)))
    assert m["physics_rms_error"] == pytest.approx(math.sqrt((25 + 0 + 9 + 1) / 4), rel=RTOL)
    assert m["physics_max_error"] == 5.0
    assert m["physics_final_error"] == 1.0
    # window of 1 s before t = 3 s: t = 2 and t = 3 (the boundary is inside) -> max(3, 1)
    assert m["physics_steady_error"] == 3.0
    # from (5, 5) to the goal (2, 1): a 3-4-5 triangle
    assert m["physics_final_goal_distance"] == 5.0


def test_steady_window_shorter_than_a_period_keeps_the_last_sample(run) -> None:
    m = _by_name(tracking_metrics(run, "kinematic", steady_window=0.5, goal=None))
    assert m["kinematic_steady_error"] == 1.0
    assert "kinematic_final_goal_distance" not in m


def test_every_metric_has_a_unit_and_a_description(run, make_trajectory) -> None:
    other = make_trajectory(T4, xy=[[3.0, 4.0]] * 4, ref_xy=[[0.0, 0.0]] * 4)
    metrics = (tracking_metrics(run, "physics", 1.0, (0.0, 0.0)) + agreement_metrics(run, other)
               + physics_metrics(run) + sampling_metrics(run, other))
    for m in metrics:
        assert m.unit in ("m", "m/s", "rad", "-") and m.description, m
        assert m.as_dict() == {"value": m.value, "unit": m.unit, "description": m.description}


def test_agreement_metrics(make_trajectory) -> None:
    ref = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [10.0, 0.0]]
    phys = make_trajectory(T4, xy=[[3.0, 4.0], [1.0, 0.0], [0.0, 2.0], [10.0, 1.0]], ref_xy=ref,
                           theta=[0.0, 0.5, -0.25, 7.0])
    kin = make_trajectory(T4, xy=[[0.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [10.0, 0.0]], ref_xy=ref,
                          label="kinematic-sampled", theta=[0.0, 0.25, 0.25, 6.0])
    m = _by_name(agreement_metrics(phys, kin))
    # |e| physics: 5, 1, 2, 1; kinematic: 0, 1, 2, 0 -> differences 5, 0, 0, 1
    assert m["max_error_difference"] == 5.0
    # car-to-car distances: 5, 2, 0, 1 (at t = 1 s both errors are 1 m, opposite sides)
    assert m["max_trajectory_distance"] == 5.0
    assert m["final_trajectory_distance"] == 1.0
    # heading differences 0, 0.25, 0.5, 1 (unwrapped: 7 - 6, not wrapped to (-pi, pi])
    assert m["max_heading_difference"] == 1.0


def test_error_difference_can_be_zero_while_the_cars_are_apart(make_trajectory) -> None:
    """Two cars on a circle around the reference point: equal |e|, 2 m apart."""
    ref = [[0.0, 0.0]] * 2
    phys = make_trajectory([0.0, 1.0], xy=[[1.0, 0.0], [0.0, 1.0]], ref_xy=ref)
    kin = make_trajectory([0.0, 1.0], xy=[[-1.0, 0.0], [0.0, -1.0]], ref_xy=ref)
    m = _by_name(agreement_metrics(phys, kin))
    assert m["max_error_difference"] == 0.0
    assert m["max_trajectory_distance"] == 2.0


def test_agreement_needs_the_same_time_grid(make_trajectory) -> None:
    a = make_trajectory([0.0, 1.0], xy=[[0.0, 0.0]] * 2)
    b = make_trajectory([0.0, 1.5], xy=[[0.0, 0.0]] * 2)
    with pytest.raises(ValueError, match="same time grid"):
        agreement_metrics(a, b)


def test_physics_metrics_with_plant_signals(make_trajectory) -> None:
    # compensator w = 0 -> commanded steering 0; achieved psi 0.1, -0.2
    tr = make_trajectory([0.0, 1.0], xy=[[0.0, 0.0]] * 2, psi=[0.1, -0.2],
                         compensator=[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
                         signals={"lateral_slip": [0.3, -0.4], "speed": [0.5, 2.5]})
    m = _by_name(physics_metrics(tr))
    assert m["lateral_slip_rms"] == pytest.approx(math.sqrt((0.09 + 0.16) / 2), rel=RTOL)
    assert m["lateral_slip_max"] == 0.4
    assert m["steering_error_rms"] == pytest.approx(math.sqrt((0.01 + 0.04) / 2), rel=RTOL)
    assert m["steering_error_max"] == 0.2
    assert m["steering_max_abs"] == 0.2
    # commanded 1, 2 vs achieved 0.5, 2.5: differences 0.5, -0.5
    assert m["speed_error_rms"] == 0.5
    assert m["speed_error_max"] == 0.5


def test_physics_metrics_without_signals_report_steering_only(make_trajectory) -> None:
    tr = make_trajectory([0.0, 1.0], xy=[[0.0, 0.0]] * 2, psi=[0.0, -0.5])
    assert set(_by_name(physics_metrics(tr))) == {"steering_error_rms", "steering_error_max",
                                                  "steering_max_abs"}


def test_sampling_metrics(make_trajectory) -> None:
    cont = make_trajectory([0.0, 1.0, 2.0], xy=[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    samp = make_trajectory([0.0, 1.0, 2.0], xy=[[0.0, 0.0], [4.0, 5.0], [2.0, 1.5]])
    m = _by_name(sampling_metrics(samp, cont))
    assert m["sampling_max_distance"] == 5.0  # (3, 4) at t = 1 s
    assert m["sampling_final_distance"] == 0.5


def test_check_tolerances() -> None:
    metrics = {"a": Metric("a", 0.02, "m", ""), "b": Metric("b", 0.0200001, "m", ""),
               "c": Metric("c", math.nan, "m", "")}
    checks = check_tolerances("s", metrics, {"a": 0.02, "b": 0.02, "c": 1.0, "missing": 1.0})
    assert [(c.metric, c.passed) for c in checks] == [
        ("a", True),  # equal to the bound passes
        ("b", False),
        ("c", False),  # NaN never passes
        ("missing", False),
    ]
    missing = checks[-1]
    assert math.isnan(missing.value) and missing.unit == "?" and missing.scenario == "s"
