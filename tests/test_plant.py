"""The plant contract: command profiles in closed form, and which plants log qpos."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams
from carsim.plant import Command, QposPlant

#: Values through tanh/cosh: a few ulps.
RTOL = 1e-15


def test_command_profile_in_closed_form() -> None:
    # w + mu2 tau = artanh(1/2) at tau = 0.5 s: psi = M/2, sech^2 = 3/4
    w_half = math.atanh(0.5)
    cmd = Command(t=3.0, u1=1.0, p1=2.0, mu1=4.0, w=0.0, mu2=2.0 * w_half, M=1.0)
    assert cmd.speed(0.0) == 1.0
    assert cmd.speed(0.5) == 2.5  # 1 + 2 (0.5) + 4 (0.5)^2 / 2
    assert cmd.steering(0.0) == 0.0
    assert cmd.steering(0.5) == pytest.approx(0.5, rel=RTOL)
    assert cmd.steering_rate(0.0) == 2.0 * w_half  # sech^2(0) = 1
    assert cmd.steering_rate(0.5) == pytest.approx(0.75 * 2.0 * w_half, rel=RTOL)


def test_the_mujoco_plant_logs_qpos_and_the_kinematic_one_does_not() -> None:
    from carsim.physics import MujocoPlant

    plant = MujocoPlant()
    assert isinstance(plant, QposPlant)
    q = plant.qpos()
    assert q.shape == (plant.model.nq,) and np.all(np.isfinite(q))
    q[:] = 1e9  # a copy: the simulator is untouched
    assert np.all(plant.qpos() != 1e9)
    assert not isinstance(KinematicPlant(CarParams()), QposPlant)


def test_steering_rate_has_no_overflow_against_the_limit() -> None:
    # w = 800: the steering pressed against its limit, where cosh(w) overflows a float.
    cmd = Command(t=0.0, u1=1.0, p1=0.0, mu1=0.0, w=800.0, mu2=0.5, M=1.0)
    assert cmd.steering_rate(0.0) == 0.0
    assert Command(0.0, 1.0, 0.0, 0.0, -800.0, 0.5, 1.0).steering_rate(0.1) == 0.0
