"""The baseline controllers' parameters follow the scenario's length and time scales."""

from __future__ import annotations

import numpy as np
import pytest

from carsim.controllers import ControllerSpec
from carsim.kinematic_plant import KinematicPlant
from carsim.scaling import scale_geometry
from carsim.scenario import Scenario
from carsim.scenario_file import scenario_from_dict
from carsim.simulate import run_sampled
from carsim.sweep.resolve import time_scaled
from carsim.trajectory import Trajectory

#: Relative agreement of a scaled run with the magnified original (as tests/test_scaling.py:
#: the same operations up to the scale factor's rounding, over a few hundred periods).
SCALED_RUN_RTOL = 1e-9
#: A controller left at its unscaled parameters drives another path: at least this far
#: from the magnified one somewhere on the run [m] (0.34 m for pure pursuit in 6 s).
UNSCALED_DEPARTURE = 1e-2
LAMBDA = 2.5


def run(sc: Scenario) -> Trajectory:
    return run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                       sc.horizon, sc.control_period, "kinematic-sampled")


def pair(kind: str) -> tuple[Scenario, Scenario]:
    doc = {"base": "lane_change", "horizon": 6.0, "controller": {"kind": kind}}
    big = scenario_from_dict({**doc, "car": {"L": LAMBDA}, "scale_to_car": True})
    return scenario_from_dict(doc), big


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pure_pursuit", "stanley", "lqr"])
def test_a_scaled_scenario_with_a_baseline_is_the_original_magnified(kind: str) -> None:
    base, big = pair(kind)
    a, b = run(base), run(big)
    np.testing.assert_allclose(b.state[:, :2], LAMBDA * a.state[:, :2], rtol=SCALED_RUN_RTOL,
                               atol=1e-12)
    np.testing.assert_allclose(b.state[:, 2:], a.state[:, 2:], rtol=SCALED_RUN_RTOL,
                               atol=1e-12)


@pytest.mark.slow
def test_the_baseline_left_unscaled_drives_another_path() -> None:
    base, big = pair("pure_pursuit")
    held = big.with_(control=base.control)
    a, b = run(base), run(held)
    assert np.max(np.abs(b.state[:, :2] - LAMBDA * a.state[:, :2])) > UNSCALED_DEPARTURE


def test_parameters_scale_by_their_units() -> None:
    pp = ControllerSpec("pure_pursuit", (("lookahead", 1.0), ("lookahead_time", 0.5)))
    got = dict(pp.scaled(length=2.0, time=0.5).params)
    assert got == {"lookahead": 2.0, "lookahead_time": 0.25, "speed_gain": 1.0, "window": 5.0}
    st = dict(ControllerSpec("stanley").scaled(length=2.0, time=0.5).params)
    assert st == {"k": 2.0, "k_soft": 4.0, "speed_gain": 1.0, "window": 5.0}
    lqr = dict(ControllerSpec("lqr").scaled(length=2.0, time=0.5).params)
    assert lqr == {"q_along": 0.25, "q_lateral": 0.25, "r_speed": 0.0625, "r_yaw_rate": 0.25,
                   "speed_step": 0.04, "yaw_rate_step": 0.02}
    dfl = ControllerSpec()
    assert dfl.scaled(length=2.0, time=0.5) is dfl


def test_scale_geometry_scales_the_controller_and_speed_scale_with_the_gains() -> None:
    base = scenario_from_dict({"base": "lane_change", "controller": {"kind": "pure_pursuit"}})
    assert dict(scale_geometry(base, 3.0).control.params)["lookahead"] == 4.5
    held = time_scaled(base, 2.0, scale_horizon=False)
    assert held.control == base.control
    faster = dict(time_scaled(base, 2.0, scale_horizon=False, scale_gains=True).control.params)
    assert faster["speed_gain"] == 1.0 and faster["window"] == 5.0
    assert faster["lookahead"] == 1.5
