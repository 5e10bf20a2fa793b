"""Calibrating a freshly built car: settle it on the floor, then measure what the plant needs.

:func:`settle` lets the car come to rest from the ``home`` keyframe and returns the settled
pose (the pose every :meth:`~carsim.physics.MujocoPlant.reset` starts from), each wheel's
effective rolling radius, and the drive servo's feed-forward and timing constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carsim.errors import SimulationError
from carsim.mujoco_gl import mujoco
from carsim.physics.checks import warning_text
from carsim.physics.config import WHEELS, PhysicsConfig


@dataclass(frozen=True, slots=True)
class Calibration:
    """What :func:`settle` measured.

    Attributes
    ----------
    q_settled : ndarray, shape (nq,)
        Generalized positions of the car at rest.
    tilt_quat : ndarray, shape (4,)
        Settled chassis attitude with its yaw removed (the tiny pitch/roll) [quaternion].
    z_settled : float
        Settled height of the chassis origin [m].
    rolling_radii : tuple of 4 float
        Radius converting each wheel's ground speed to its spin rate, order :data:`WHEELS`
        [m] (``PhysicsConfig.rolling_radius``).
    contact_radii : tuple of 4 float
        Measured hub height above each wheel's contact point [m].
    drive_radius : float
        Mean of the rear rolling radii: speed to differential rate [m].
    drive_inertia : float
        Inertia of the car reflected to the differential [kg m^2].
    drive_ff : float
        Acceleration feed-forward time ``J / kv`` of the drive servo [s] (0 when disabled).
    drive_lead : float
        How early the drive profile is evaluated [s]: one timestep with an explicit
        integrator, 0 with an implicit one.
    """

    q_settled: np.ndarray
    tilt_quat: np.ndarray
    z_settled: float
    rolling_radii: tuple[float, ...]
    contact_radii: tuple[float, ...]
    drive_radius: float
    drive_inertia: float
    drive_ff: float
    drive_lead: float


def settle(model: mujoco.MjModel, data: mujoco.MjData, config: PhysicsConfig, *, key: int,
           qroot: int, vroot: int, tyres: tuple[int, ...], wheel_bodies: tuple[int, ...],
           vspin: tuple[int, ...], drive: int, wheel_radius: float) -> Calibration:
    """Let the car come to rest from keyframe ``key``; measure the settled pose and radii.

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        The car; ``data`` is left in the settled state.
    config : PhysicsConfig
        ``settle_time``, ``rolling_radius`` and ``drive_feedforward`` are used.
    key : int
        Keyframe id of the starting pose.
    qroot, vroot : int
        ``qpos`` / ``qvel`` addresses of the chassis free joint.
    tyres, wheel_bodies, vspin : tuple of 4 int
        Tyre geom ids, wheel body ids and spin-joint dof addresses, order :data:`WHEELS`.
    drive : int
        Actuator id of the drive velocity servo.
    wheel_radius : float
        Geometric tyre radius [m] (``rolling_radius="geometric"``).

    Raises
    ------
    SimulationError
        If settling produced a MuJoCo warning or left a wheel off the floor.
    """
    m, d = model, data
    mujoco.mj_resetDataKeyframe(m, d, key)
    d.ctrl[:] = 0.0
    n = int(round(config.settle_time / float(m.opt.timestep)))
    for _ in range(n):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    if d.warning.number.any():
        raise SimulationError(d.time, f"settling the car produced {warning_text(d)}")
    q_settled = d.qpos.copy()
    q = q_settled[qroot + 3:qroot + 7]
    # Remove the yaw of the settled attitude; keep its tiny pitch/roll.
    yaw = math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2))
    qy = np.array([math.cos(-0.5 * yaw), 0.0, 0.0, math.sin(-0.5 * yaw)])
    tilt = np.empty(4)
    mujoco.mju_mulQuat(tilt, qy, q)
    radii = []
    geoms = d.contact.geom[:d.ncon]
    for w, g, b in zip(WHEELS, tyres, wheel_bodies, strict=True):
        rows = [i for i in range(d.ncon) if g in geoms[i]]
        if not rows:
            raise SimulationError(d.time, f"after settling, wheel {w} does not touch the floor")
        contact_z = float(np.mean([d.contact.pos[i][2] for i in rows]))
        radii.append(float(d.xpos[b][2]) - contact_z)
    rr = config.rolling_radius
    if rr == "contact":
        rolling = tuple(radii)
    elif rr == "geometric":
        rolling = (wheel_radius,) * 4
    else:
        rolling = (float(rr),) * 4
    drive_radius = 0.5 * (rolling[0] + rolling[1])
    # Inertia reflected to the differential: 2 T / omega_m^2 for rigid rolling straight
    # ahead at mean wheel rate omega_m = 1 (chassis speed r, wheel i at r / r_i).
    qvel = np.zeros(m.nv)
    qvel[vroot] = drive_radius
    for v, r in zip(vspin, rolling, strict=True):
        qvel[v] = drive_radius / r
    mq = np.empty(m.nv)
    mujoco.mj_mulM(m, d, mq, qvel)
    inertia = float(qvel @ mq)
    kv = float(m.actuator_gainprm[drive][0])
    tff = inertia / kv if (config.drive_feedforward and kv > 0.0) else 0.0
    # With an explicit actuator (Euler), the velocity reached after step k is the servo
    # target of step k - 1, and it moves the car over step k: evaluate the drive profile
    # one step early so that the velocity used over step k is u1 at its midpoint.
    implicit = m.opt.integrator in (mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                    mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    return Calibration(
        q_settled=q_settled, tilt_quat=tilt / np.linalg.norm(tilt),
        z_settled=float(q_settled[qroot + 2]), rolling_radii=rolling,
        contact_radii=tuple(radii), drive_radius=drive_radius, drive_inertia=inertia,
        drive_ff=tff, drive_lead=0.0 if implicit else float(m.opt.timestep))
