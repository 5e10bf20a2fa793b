"""Which instant the MuJoCo car's sensor samples represent (issue 19's creep budget).

The step is ``mj_step2`` then ``mj_step1`` (semi-implicit Euler): after it the pose sensors
(``framepos``, ``framexaxis``, the knuckles' ``jointpos``) hold the pose at the end of the
step, ``t_{n+1}``, and the velocity sensors (``velocimeter``, ``gyro``) hold ``v_{n+1}``,
the velocity that moved the car over the step ``(t_n, t_{n+1}]``, expressed in the frame at
its end. The motion over the step is best seen in the frame at its midpoint, half a step's
rotation ``h r / 2`` earlier: seen there, the sideways velocity is ``lateral_slip + h r v / 2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.plant import Command

#: Pose and velocity of one step: the position update is h times the new velocity, so they
#: agree to the rounding of positions of order 10 m over a step of 1 ms.
SAME_MOTION_TOL = 1e-9
#: The corrected slip against the pose-derived one: the midpoint frame is exact to the
#: second order in the step's rotation (h r ~ 1e-3 rad).
RATIO_TOL = 1e-5
#: The creep prediction against the slip: the budget's first-order model of the soft
#: contact (the sweeps found it to within 0.2 % below mu g).
CREEP_TOL = 5e-3


def _one_step(h: float) -> tuple[MujocoPlant, np.ndarray, np.ndarray]:
    """Shipped car at mu = 0.65, tau_c = 4 ms on a steady 3 m/s circle; qpos before and
    after one more step."""
    p = MujocoPlant(PhysicsConfig(timestep=h, friction=0.65, contact_timeconst=0.004))
    M = p.params.M
    p.reset(CarState(0.0, 0.0, 0.0, 0.3), 3.0)
    cmd = Command(0.0, 3.0, 0.0, 0.0, math.atanh(0.3 / M), 0.0, M)
    p.advance(cmd, 2.0)
    q0 = p.data.qpos[:7].copy()
    p.advance(cmd, h)
    return p, q0, p.data.qpos[:7].copy()


def _yaw(q: np.ndarray) -> float:
    return math.atan2(2 * (q[3] * q[6] + q[4] * q[5]), 1 - 2 * (q[5] ** 2 + q[6] ** 2))


def _pose_slip(q0: np.ndarray, q1: np.ndarray, h: float) -> float:
    """Sideways velocity of the rear axle from two poses, in the mid-step frame [m/s]."""
    dx, dy = (q1[:2] - q0[:2]) / h
    th = 0.5 * (_yaw(q0) + _yaw(q1))
    return -dx * math.sin(th) + dy * math.cos(th)


@pytest.mark.parametrize("h", [0.5e-3, 1e-3, 2e-3])
def test_pose_and_velocity_sensors_of_a_step_describe_the_same_motion(h: float) -> None:
    p, q0, q1 = _one_step(h)
    s = p.model.sensor("rear_axle_pos")
    pos = p.data.sensordata[s.adr[0]:s.adr[0] + 3]
    assert np.array_equal(pos[:2], q1[:2])  # the pose sensor: the end of the step
    rot = p.data.xmat[p._chassis].reshape(3, 3)
    v = p.model.sensor("rear_axle_vel")
    v_world = rot @ p.data.sensordata[v.adr[0]:v.adr[0] + 3]
    np.testing.assert_allclose((q1[:2] - q0[:2]) / h, v_world[:2],
                               atol=SAME_MOTION_TOL * 10.0 / h)


@pytest.mark.parametrize("h", [0.5e-3, 1e-3, 2e-3])
def test_slip_in_the_mid_step_frame_is_the_motion(h: float) -> None:
    p, q0, q1 = _one_step(h)
    dg = p.diagnostics()
    end_frame = dg["lateral_slip"] - 0.5 * h * dg["yaw_rate"] * dg["speed"]  # the sensor's
    assert dg["lateral_slip"] / _pose_slip(q0, q1, h) == pytest.approx(1.0, abs=RATIO_TOL)
    assert abs(end_frame / _pose_slip(q0, q1, h) - 1.0) > 0.1  # the sensor alone is not


def test_logged_lateral_slip_is_the_motion() -> None:
    h = 1e-3
    p, q0, q1 = _one_step(h)
    assert p.diagnostics()["lateral_slip"] / _pose_slip(q0, q1, h) == pytest.approx(
        1.0, abs=RATIO_TOL)


@pytest.mark.parametrize("h", [0.5e-3, 1e-3, 2e-3])
def test_the_creep_prediction_is_the_logged_slip_and_the_motion(h: float) -> None:
    """On the steady circle (0.44 mu g) the logged slip is the predicted creep
    a_c (tau_c - h) / 2, at every timestep: the budget books no sensor timing as creep."""
    from carsim.metrics import creep_prediction

    p, q0, q1 = _one_step(h)
    dg = p.diagnostics()
    a_c = abs(dg["speed"] * dg["yaw_rate"])
    predicted = float(creep_prediction(np.array([a_c]), 0.004, h)[0])
    assert abs(dg["lateral_slip"]) / predicted == pytest.approx(1.0, abs=CREEP_TOL)
    assert abs(_pose_slip(q0, q1, h)) / predicted == pytest.approx(1.0, abs=CREEP_TOL)
