"""The compiled continuous-time run (carsim.fast.continuous) against scipy's (carsim.simulate).

Two claims, on every built-in scenario:

* the compiled log (dense output on the grid, the law at every grid point) is the Python
  log bit for bit, given the same integrated segments (scipy's);
* the compiled integrator (scipy's DOP853 ported) agrees with scipy's solution within
  scipy's own integration error: the two differ only in the rounding of sums that scipy
  forms with BLAS, which moves the step sizes, not the accuracy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import carsim.simulate as simulate
from carsim.errors import ControllerSingularityError
from carsim.fast.continuous import continuous_log_fast, run_continuous_fast
from carsim.fast.dispatch import LOOP_ENV, run_continuous_auto
from carsim.kinematics import CarState
from carsim.references import CircleReference
from carsim.scenario import SCENARIOS, get_scenario
from carsim.simulate import (
    Segment,
    continuous_log,
    integrate_continuous,
    run_continuous,
    scipy_segment_solver,
)
from carsim.trajectory import Trajectory
from tests.log_diff import differences

#: The quick tier's case: the shuttle past its coasting (both speed events), shortened.
QUICK = ("shuttle", 35.0)
#: The compiled and scipy's solutions differ by at most this multiple of scipy's own
#: integration error (its distance to scipy at 100x tighter tolerances): they are two
#: runs of the same method whose step sizes differ by rounding (measured ratio <= 1.0).
AGREEMENT_FACTOR = 2.0
#: ... plus this floor, for arrays whose integration error is at the rounding level.
AGREEMENT_FLOOR = 1e-12
#: The tighter tolerances of the accuracy reference: 100x CONTINUOUS_RTOL / ATOL.
TIGHT = 0.01
#: Policy events at the same instants [s]: Brent's tolerance on the event is 4 eps t.
EVENT_TIME_TOL = 1e-12
ARRAYS = ("state", "compensator", "inputs")


def assert_same_logs(a: Trajectory, b: Trajectory) -> None:
    assert differences(a, b) == []


def scenarios() -> list:
    """``(name, horizon)``: the quick case, then every built-in scenario in full (slow)."""
    return [QUICK, *(pytest.param(name, None, marks=pytest.mark.slow) for name in SCENARIOS)]


def run_args(name: str, horizon: float | None = None, period: float = 0.01) -> tuple:
    sc = get_scenario(name).with_(control_period=period)
    sc = sc.with_(horizon=horizon) if horizon is not None else sc
    return sc, (sc.initial, sc.u1, sc.p1, sc.horizon, period, "kinematic-continuous")


@pytest.mark.parametrize(("name", "horizon"), scenarios())
def test_compiled_log_is_the_python_log_bit_for_bit(name: str, horizon: float | None) -> None:
    sc, args = run_args(name, horizon)
    logs: dict[str, Trajectory] = {}

    def both(controller, segments: list[Segment], t_grid, horizon, label, check_finite):
        logs["python"] = continuous_log(controller, segments, t_grid, horizon, label,
                                        check_finite)
        logs["compiled"] = continuous_log_fast(controller, segments, t_grid, horizon, label,
                                               check_finite)
        return logs["python"]

    c = sc.controller()
    integrate_continuous(c, *args, scipy_segment_solver(c), both)
    assert_same_logs(logs["python"], logs["compiled"])
    assert_same_logs(logs["python"], run_continuous(sc.controller(), *args))


def largest_difference(a: Trajectory, b: Trajectory) -> dict[str, float]:
    return {k: float(np.abs(getattr(a, k) - getattr(b, k)).max()) for k in ARRAYS}


@pytest.mark.parametrize(("name", "horizon"), [pytest.param(*QUICK, marks=pytest.mark.slow),
                                               *scenarios()[1:]])
def test_compiled_run_agrees_with_scipy_within_scipy_integration_error(
        name: str, horizon: float | None, monkeypatch: pytest.MonkeyPatch) -> None:
    sc, args = run_args(name, horizon)
    scipy_run = run_continuous(sc.controller(), *args)
    compiled = run_continuous_fast(sc.controller(), *args)
    monkeypatch.setattr(simulate, "CONTINUOUS_RTOL", TIGHT * simulate.CONTINUOUS_RTOL)
    monkeypatch.setattr(simulate, "CONTINUOUS_ATOL", TIGHT * simulate.CONTINUOUS_ATOL)
    tight = run_continuous(sc.controller(), *args)
    apart = largest_difference(compiled, scipy_run)
    scipy_error = largest_difference(scipy_run, tight)
    for k in ARRAYS:
        assert apart[k] <= AGREEMENT_FACTOR * scipy_error[k] + AGREEMENT_FLOOR, (k, apart,
                                                                                 scipy_error)
    np.testing.assert_array_equal(compiled.t, scipy_run.t)
    np.testing.assert_array_equal(compiled.reference, scipy_run.reference)
    assert [(e.kind, e.detail) for e in compiled.events] == [
        (e.kind, e.detail) for e in scipy_run.events]
    for e, f in zip(compiled.events, scipy_run.events, strict=True):
        assert abs(e.t - f.t) < EVENT_TIME_TOL


def test_loop_env_python_keeps_the_scipy_route_bit_for_bit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    sc, args = run_args("lane_change", 5.0)
    notes: list[str] = []
    monkeypatch.setenv(LOOP_ENV, "python")
    chosen = run_continuous_auto(sc.controller(), *args, note=notes.append)
    assert_same_logs(chosen, run_continuous(sc.controller(), *args))
    assert notes == []
    monkeypatch.delenv(LOOP_ENV)
    assert_same_logs(run_continuous_auto(sc.controller(), *args, note=notes.append),
                     run_continuous_fast(sc.controller(), *args))
    assert notes == []


def test_a_reference_of_its_own_runs_through_scipy_with_a_note() -> None:
    class OwnCircle(CircleReference):
        """A subclass: the compiled kernels cannot know its ``sample``."""

    sc = get_scenario("circle").with_(reference=OwnCircle(R=15.0, omega=0.017), horizon=5.0)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "kinematic-continuous")
    notes: list[str] = []
    chosen = run_continuous_auto(sc.controller(), *args, note=notes.append)
    assert_same_logs(chosen, run_continuous(sc.controller(), *args))
    assert len(notes) == 1 and "scipy's integrator" in notes[0] and "OwnCircle" in notes[0]


def test_infeasible_curve_is_the_same_typed_steering_error_compiled() -> None:
    """A 0.4 m circle is tighter than psi <= pi/3 allows (as in test_closed_loop)."""
    sc = get_scenario("circle").with_(reference=CircleReference(R=0.4, omega=0.5),
                                      horizon=20.0, initial=CarState(0.4, 0.0, 1.5708, 0.0),
                                      u1=0.2)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "kinematic-continuous")
    errors = []
    for run in (run_continuous, run_continuous_fast):
        with pytest.raises(ControllerSingularityError) as info:
            run(sc.controller(), *args)
        errors.append(info.value)
    assert errors[0].cause == errors[1].cause == "steering_limit"
    assert math.isclose(errors[0].t, errors[1].t, abs_tol=1e-9)
    partial = [simulate.take_partial(e) for e in errors]
    assert partial[0] is not None and partial[1] is not None
    np.testing.assert_array_equal(partial[0].t, partial[1].t)
