"""The ideal closed loop: the paper's two simulations, eq. (28), and the sampled-data form."""

import math
from dataclasses import replace

import numpy as np
import pytest

from carsim.flatness import z_coordinates
from carsim.kinematic_plant import KinematicPlant
from carsim.scenario import get_scenario
from carsim.simulate import run_continuous, run_sampled
from carsim.trajectory import Trajectory

#: Paper parking, issue target: end within 1 mm of the goal at t = 100 s.
PARKING_GOAL_TOL = 1e-3
#: ... with heading within 0.01 rad of -pi.
PARKING_HEADING_TOL = 0.01
#: Paper circle, issue target: tracking error below 0.1 mm after t = 200 s.
CIRCLE_ERROR_TOL = 1e-4
#: Speed on the circle must settle at R*omega; the slowest error mode has decayed by
#: exp(-0.1*200) ~ 2e-9 at 200 s, so 1e-6 m/s leaves room for the initial transient.
CIRCLE_SPEED_TOL = 1e-6
#: One RK4 step per period vs 0.1 ms substeps: measured 6e-12 m over 100 s of parking.
RK4_SUBSTEP_ATOL = 1e-9
#: Closed-loop errors vs the closed form of (28), relative to the largest error of the run
#: (parking starts with zero position error but a 2 m/s velocity error). The integrator
#: runs at rtol 1e-11; 1e-6 is the paper-level claim we check.
ERROR_DYNAMICS_RTOL = 1e-6
#: The quick check of (28) evaluates the closed form at every 100th instant (each 1 s): the
#: closed form costs one matrix exponential per instant (40 001 on the circle).
EQ28_QUICK_STRIDE = 100


@pytest.fixture(scope="module")
def parking() -> Trajectory:
    sc = get_scenario("parking")
    return run_continuous(sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon,
                          sc.control_period)


@pytest.fixture(scope="module")
def circle() -> Trajectory:
    sc = get_scenario("circle")
    return run_continuous(sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon,
                          sc.control_period)


def test_parking_reaches_the_goal_facing_minus_pi(parking: Trajectory) -> None:
    assert parking.t[-1] == 100.0
    assert math.hypot(parking.x[-1], parking.y[-1]) < PARKING_GOAL_TOL
    assert abs(parking.theta[-1] - (-math.pi)) < PARKING_HEADING_TOL


def test_circle_tracks_after_200_s_at_speed_r_omega(circle: Trajectory) -> None:
    late = circle.t >= 200.0
    assert circle.error_norm[late].max() < CIRCLE_ERROR_TOL
    assert np.abs(circle.u1[late] - 15.0 * 0.017).max() < CIRCLE_SPEED_TOL


@pytest.mark.parametrize(("name", "stride"), [
    ("parking", 1), pytest.param("circle", 1, marks=pytest.mark.slow),
    ("circle", EQ28_QUICK_STRIDE),
])
@pytest.mark.slow
def test_errors_follow_the_closed_form_of_eq_28(name: str, stride: int, request) -> None:
    """At every ``stride``-th instant (the circle's every instant is in the slow tier)."""
    full: Trajectory = request.getfixturevalue(name)
    traj = replace(full, t=full.t[::stride], state=full.state[::stride],
                   reference=full.reference[::stride])
    sc = get_scenario(name)
    ref0 = sc.reference.sample(0.0)
    w0 = math.atanh(sc.initial.psi / sc.params.M)
    vx, ax, vy, ay = z_coordinates(sc.initial.theta, w0, sc.u1, sc.p1, sc.params)
    e0 = np.array([[sc.initial.x - ref0.x, vx - ref0.vx, ax - ref0.ax],
                   [sc.initial.y - ref0.y, vy - ref0.vy, ay - ref0.ay]])
    expected = sc.gains.error_response(e0, traj.t)
    scale = np.abs(expected).max()
    assert np.abs(traj.error - expected).max() / scale < ERROR_DYNAMICS_RTOL


@pytest.mark.parametrize("name", ["parking", "circle"])
def test_steering_stays_strictly_inside_the_limit(name: str, request) -> None:
    traj: Trajectory = request.getfixturevalue(name)
    assert np.all(np.abs(traj.psi) < math.pi / 3)


def test_sampled_loop_converges_to_the_continuous_one_at_first_order(parking) -> None:
    """Sampling is an effect of its own: it shrinks ~linearly with the control period."""
    sc = get_scenario("parking").with_(horizon=30.0)
    cont = parking
    n = round(30.0 / sc.control_period) + 1
    dists = []
    for period in (0.02, 0.01):
        s = sc.with_(control_period=period)
        tr = run_sampled(s.controller(), KinematicPlant(s.params), s.initial, s.u1, s.p1,
                         s.horizon, period, "kinematic-sampled")
        step = round(0.01 / period) if period < 0.01 else 1
        cx, cy = cont.x[:n], cont.y[:n]
        k = round(period / 0.01)
        dists.append(np.hypot(tr.x[::step] - cx[::k], tr.y[::step] - cy[::k]).max())
    ratio = dists[0] / dists[1]
    assert 1.7 < ratio < 2.3, f"halving the period divided the sampling error by {ratio:.2f}"


def test_same_scenario_gives_bit_identical_results() -> None:
    sc = get_scenario("circle").with_(horizon=20.0)
    runs = [run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1,
                        sc.p1, sc.horizon, sc.control_period, "kinematic-sampled")
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].state, runs[1].state)
    np.testing.assert_array_equal(runs[0].inputs, runs[1].inputs)


@pytest.mark.slow
def test_one_rk4_step_per_period_matches_fine_substeps(monkeypatch) -> None:
    """The fast path (one RK4 step per 10 ms period) beside a 0.1 ms reference."""
    import carsim.kinematic_plant as kp

    sc = get_scenario("parking").with_(horizon=30.0)

    def run() -> Trajectory:
        return run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1,
                           sc.p1, sc.horizon, sc.control_period, "kinematic-sampled")

    fast = run()
    monkeypatch.setattr(kp, "MAX_SUBSTEP", 1e-4)
    fine = run()
    assert np.hypot(fast.x - fine.x, fast.y - fine.y).max() < RK4_SUBSTEP_ATOL


@pytest.mark.parametrize("form", ["continuous", "sampled"])
def test_infeasible_curve_is_a_typed_steering_error_in_both_forms(form: str) -> None:
    """A 0.4 m circle is tighter than psi <= pi/3 allows (L / tan(pi/3) = 0.58 m)."""
    from carsim.errors import ControllerSingularityError
    from carsim.kinematics import CarState
    from carsim.references import CircleReference

    sc = get_scenario("circle").with_(reference=CircleReference(R=0.4, omega=0.5),
                                      horizon=20.0, initial=CarState(0.4, 0.0, 1.5708, 0.0),
                                      u1=0.2)
    with pytest.raises(ControllerSingularityError) as info:
        if form == "continuous":
            run_continuous(sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon,
                           sc.control_period)
        else:
            run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1,
                        sc.p1, sc.horizon, sc.control_period, "kinematic-sampled")
    assert info.value.cause == "steering_limit" and 1.0 < info.value.t < 3.0
