"""The compiled kinematic sampled loop equals the Python loop bit for bit.

Every built-in scenario at 100 Hz (full horizon) and 1 kHz (the first KHZ_HORIZON
seconds), through :func:`carsim.fast.dispatch.run_sampled_auto` against
:func:`carsim.simulate.run_sampled` on :class:`KinematicPlant`; and the same failure.
"""

from __future__ import annotations

import math

import pytest
from test_fast_dispatch import KHZ_HORIZON, differences

from carsim.controller import SingularityPolicy
from carsim.errors import ControllerSingularityError
from carsim.experiment import run_scenario
from carsim.fast import dispatch
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarState
from carsim.references import ParkingReference
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.simulate import run_sampled as python_loop
from carsim.simulate import take_partial
from carsim.trajectory import Trajectory


def _both(sc: Scenario) -> tuple[Trajectory, Trajectory]:
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "kinematic-sampled")
    ref = python_loop(sc.controller(), KinematicPlant(sc.params), *args)
    notes: list[str] = []
    fast, how = dispatch.run_sampled_auto(sc.controller(), KinematicPlant(sc.params), *args,
                                          note=notes.append)
    assert (how, notes) == ("compiled", [])
    return ref, fast


def test_a_short_run_is_compiled_and_equal() -> None:
    for period in (0.01, 0.001):
        ref, fast = _both(get_scenario("figure_eight").with_(horizon=2.0,
                                                            control_period=period))
        assert not differences(ref, fast)


def test_run_scenario_compiles_the_kinematic_run() -> None:
    res = run_scenario(get_scenario("lane_change").with_(horizon=1.0), "kinematic")
    assert res.loops == {"kinematic-sampled": "compiled"}


class _OwnParking(ParkingReference):
    """A reference type the compiled loop does not know."""


def test_an_unknown_reference_runs_python() -> None:
    sc = get_scenario("parking").with_(horizon=0.5,
                                       reference=_OwnParking(x0=1.0, y0=10.0))
    notes: list[str] = []
    _, how = dispatch.run_sampled_auto(sc.controller(), KinematicPlant(sc.params), sc.initial,
                                       sc.u1, sc.p1, sc.horizon, sc.control_period, "k",
                                       note=notes.append)
    assert how == "python" and len(notes) == 1 and "_OwnParking" in notes[0]


@pytest.mark.slow
@pytest.mark.parametrize("period", [0.01, 0.001])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_builtin_scenarios_bit_identical(name: str, period: float) -> None:
    sc = get_scenario(name).with_(control_period=period)
    if period < 0.01:
        sc = sc.with_(horizon=min(sc.horizon, KHZ_HORIZON))
    ref, fast = _both(sc)
    assert not differences(ref, fast)


def test_a_singular_run_fails_the_same_way() -> None:
    """The paper's parking start turned by 0.3 rad: the decoupling matrix turns singular."""
    sc = get_scenario("parking")
    sc = sc.with_(horizon=4.0, initial=CarState(sc.initial.x, sc.initial.y, 0.3, 0.0),
                  policy=SingularityPolicy())
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "kinematic-sampled")
    with pytest.raises(ControllerSingularityError) as want:
        python_loop(sc.controller(), KinematicPlant(sc.params), *args)
    with pytest.raises(ControllerSingularityError) as got:
        dispatch.run_sampled_auto(sc.controller(), KinematicPlant(sc.params), *args)
    assert str(got.value) == str(want.value)
    log_w, log_g = take_partial(want.value), take_partial(got.value)
    assert log_w is not None and log_g is not None and len(log_w.t) > 1
    assert math.isnan(log_w.inputs[-1, 0]) and not differences(log_w, log_g)
