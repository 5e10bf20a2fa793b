"""A controller with its arithmetic compiled by numba, as docs/controllers.md shows it."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from carsim.controllers import Drive, PythonController
from carsim.experiment import make_physics_plant
from carsim.fast.dispatch import COMPILED_PLANT, run_sampled_auto
from carsim.scenario import get_scenario

#: numba's math (LLVM's libm calls) and CPython's may differ in the last bit of a cos or
#: atan; over 300 periods of the closed loop that stays far below this [m, rad].
SAME_LAW = 1e-9


def carrot(x: float, y: float, theta: float, rx: float, ry: float, vr: float, ax: float,
           ay: float, gain: float, L: float) -> tuple[float, float]:
    """The docs' Carrot law on plain floats: (speed [m/s], steering [rad])."""
    c, s = math.cos(theta), math.sin(theta)
    along = c * (rx - x) + s * (ry - y)
    speed = max(0.0, vr + gain * along)
    dx, dy = ax - x, ay - y
    curvature = 2.0 * (c * dy - s * dx) / max(dx * dx + dy * dy, 1e-9)
    return speed, math.atan(L * curvature)


class Carrot:
    """The Carrot controller, its law in Python or (``kernel``) compiled."""

    def __init__(self, kernel=carrot, preview: float = 1.0, gain: float = 0.5) -> None:
        self.kernel, self.preview, self.gain = kernel, preview, gain

    def reset(self, scenario, first) -> None:
        self.reference, self.L = scenario.reference, scenario.params.L

    def update(self, m) -> Drive:
        now, ahead = self.reference.sample(m.t), self.reference.sample(m.t + self.preview)
        speed, steering = self.kernel(m.x, m.y, m.theta, now.x, now.y,
                                      math.hypot(now.vx, now.vy), ahead.x, ahead.y,
                                      self.gain, self.L)
        return Drive(speed, steering)


@pytest.mark.slow
def test_a_numba_kernel_in_update_runs_on_the_compiled_plant_as_the_python_law() -> None:
    sc = get_scenario("lane_change").with_(horizon=3.0)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    runs = {}
    for name, kernel in (("python", carrot), ("numba", numba.njit(carrot))):
        ctl = PythonController(Carrot(kernel), sc, sc.policy.steering_margin)
        runs[name], loop = run_sampled_auto(ctl, make_physics_plant(sc), *args)
        assert loop == COMPILED_PLANT
    np.testing.assert_allclose(runs["numba"].state, runs["python"].state, rtol=0,
                               atol=SAME_LAW)
