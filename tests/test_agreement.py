"""Physics and kinematic tracking errors agree: every scenario through both plants.

The kinematic side is the same sampled-data loop as the physics car (same control period),
so sampling is not booked as physics error; the paper's two scenarios run in full. Each
scenario runs once per session (the ``scenario_run`` fixture of conftest.py), shared with the
command-line tests of the same runs.
"""

import math

import numpy as np
import pytest

from carsim.experiment import run_scenario
from carsim.scenario import SCENARIOS, get_scenario

#: Issue target for every scenario: the two cars never more than 2 cm apart. The physics
#: car's slip, actuator lag and rolling-radius error stay at the millimetre level.
MAX_TRAJECTORY_DISTANCE = 0.02
#: The MuJoCo car slips and its actuators lag, so over a whole run it is never within 10 um
#: of the ideal car (least measured: 7e-5 m, shuttle). Closer, and the "two plants" would be
#: one plant twice: every agreement bound would hold trivially.
MIN_TRAJECTORY_DISTANCE = 1e-5
#: Metrics recomputed from the raw arrays by another formula: rounding of metre-scale
#: distances only, far below the micrometres being compared.
RECOMPUTE_ATOL = 1e-12
#: Paper parking target: the physics car ends within 1 cm of the goal at 100 s.
PARKING_GOAL_DISTANCE = 0.01
#: Paper circle target: steady-state error over the last 100 s of 400 s within 1 cm.
CIRCLE_STEADY_ERROR = 0.01
#: The steering limit pi/3, with room for the servo's numerical overshoot at the stop.
STEERING_LIMIT = math.pi / 3 + 1e-6


def _norm(a: np.ndarray) -> np.ndarray:
    """Row norms of an (N, 2) array, written out (not the code under test's hypot)."""
    return np.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_physics_and_kinematic_runs_agree(scenario_run, name: str) -> None:
    r = scenario_run(name)
    phys, kin = r.runs["physics"], r.runs["kinematic-sampled"]
    # One loop compared with itself across plants: same instants, same reference samples.
    assert np.array_equal(phys.t, kin.t) and np.array_equal(phys.reference, kin.reference)
    # The metrics are of these two runs (not of the continuous one), recomputed from the
    # state and reference arrays.
    dist = _norm(phys.state[:, :2] - kin.state[:, :2])
    e_phys = _norm(phys.state[:, :2] - phys.reference[:, 0, :])
    e_kin = _norm(kin.state[:, :2] - kin.reference[:, 0, :])
    assert r.value("max_trajectory_distance") == pytest.approx(dist.max(), abs=RECOMPUTE_ATOL)
    assert r.value("final_trajectory_distance") == pytest.approx(dist[-1], abs=RECOMPUTE_ATOL)
    assert r.value("max_error_difference") == pytest.approx(np.abs(e_phys - e_kin).max(),
                                                            abs=RECOMPUTE_ATOL)
    assert MIN_TRAJECTORY_DISTANCE < r.value("max_trajectory_distance") \
        <= MAX_TRAJECTORY_DISTANCE


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_scenario_tolerances_hold(scenario_run, name: str) -> None:
    r = scenario_run(name)
    for metric, tol in r.scenario.tolerances.items():
        assert r.value(metric) <= tol, f"{name}: {metric} = {r.value(metric):.4g} > {tol}"


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_measured_steering_never_exceeds_the_limit(scenario_run, name: str) -> None:
    r = scenario_run(name)
    assert np.abs(r.runs["physics"].measured[:, 3]).max() <= STEERING_LIMIT


@pytest.mark.slow
def test_paper_parking_physics_target(scenario_run) -> None:
    r = scenario_run("parking")
    assert r.runs["physics"].t[-1] == 100.0
    assert r.value("physics_final_goal_distance") <= PARKING_GOAL_DISTANCE


@pytest.mark.slow
def test_physics_parking_run_past_100_s_parks_at_the_singularity() -> None:
    """The paper's argument meets a physical car: the policy stops it, no error, no NaN."""
    r = run_scenario(get_scenario("parking").with_(horizon=140.0), "physics")
    tr = r.runs["physics"]
    assert [e.kind for e in tr.events] == ["parked"]
    parked_at = tr.events[0].t
    after = tr.t > parked_at + 0.1
    assert np.all(tr.u1[after] == 0.0) and np.all(np.isfinite(tr.state))
    assert r.value("physics_final_goal_distance") <= PARKING_GOAL_DISTANCE


@pytest.mark.slow
def test_paper_circle_physics_target(scenario_run) -> None:
    r = scenario_run("circle")
    assert r.runs["physics"].t[-1] == 400.0 and r.scenario.steady_seconds == 100.0
    assert r.value("physics_steady_error") <= CIRCLE_STEADY_ERROR


@pytest.mark.slow
def test_shuttle_crosses_zero_speed_under_the_coast_policy(scenario_run) -> None:
    r = scenario_run("shuttle")
    for label in ("kinematic-sampled", "physics"):
        tr = r.runs[label]
        assert tr.u1.min() < 0.0 < tr.u1.max(), f"{label} never reversed"
        kinds = [e.kind for e in tr.events]
        assert "coast_start" in kinds and "coast_end" in kinds


def test_same_scenario_and_seed_give_bit_identical_physics_logs() -> None:
    sc = get_scenario("lane_change").with_(horizon=5.0)
    from dataclasses import replace
    sc = sc.with_(physics=replace(sc.physics, noise_std=(1e-3, 1e-3, 1e-3, 1e-3), seed=7))
    a, b = (run_scenario(sc, "physics").runs["physics"] for _ in range(2))
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.measured, b.measured)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    c = run_scenario(sc.with_(physics=replace(sc.physics, seed=8)), "physics").runs["physics"]
    assert not np.array_equal(a.measured, c.measured)
