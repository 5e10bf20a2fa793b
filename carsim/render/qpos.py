"""Generalized positions of the car between logged instants, and from kinematic states.

Between logged instants, positions and hinge angles are interpolated linearly and
quaternions by normalized linear interpolation (on the shorter arc), so any control
period works.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from carsim.errors import ConfigurationError
from carsim.render.gl import mujoco
from carsim.render.scene import DEFAULT_MODEL_PATH, CarShape


class Interp:
    """Piecewise-linear interpolation of rows of a time series, clamped at the ends.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Strictly increasing sample times [s].
    """

    def __init__(self, t: np.ndarray) -> None:
        self.t = np.asarray(t, dtype=float)

    def weights(self, tq: float) -> tuple[int, float]:
        """Interval ``k`` and weight ``a`` in [0, 1] of ``t[k + 1]`` at the query time."""
        t = self.t
        if t.shape[0] == 1:
            return 0, 0.0
        k = int(np.searchsorted(t, tq, side="right")) - 1
        k = min(max(k, 0), t.shape[0] - 2)
        a = (tq - t[k]) / (t[k + 1] - t[k])
        return k, min(max(a, 0.0), 1.0)

    def rows(self, values: np.ndarray, tq: float) -> np.ndarray:
        """``values`` (N, ...) at ``tq`` [s]."""
        k, a = self.weights(tq)
        if values.shape[0] == 1:
            return values[0].copy()
        return (1.0 - a) * values[k] + a * values[k + 1]


def quaternion_slots(model: mujoco.MjModel) -> list[int]:
    """qpos addresses of the quaternions of free and ball joints."""
    slots = []
    for j in range(model.njnt):
        adr = int(model.jnt_qposadr[j])
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            slots.append(adr + 3)
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            slots.append(adr)
    return slots


def interpolate_qpos(interp: Interp, qpos: np.ndarray, quat_slots: Sequence[int],
                     tq: float) -> np.ndarray:
    """Generalized positions at time ``tq``: linear, quaternions normalized-lerped.

    Parameters
    ----------
    interp : Interp
        Interpolator over the logged times.
    qpos : ndarray, shape (N, nq)
        Logged generalized positions.
    quat_slots : sequence of int
        qpos addresses where a unit quaternion starts.
    tq : float
        Query time [s].

    Returns
    -------
    ndarray, shape (nq,)
    """
    k, a = interp.weights(tq)
    if qpos.shape[0] == 1:
        return qpos[0].copy()
    q0, q1 = qpos[k], qpos[k + 1]
    q = (1.0 - a) * q0 + a * q1
    for s in quat_slots:
        p0, p1 = q0[s:s + 4], q1[s:s + 4]
        if float(np.dot(p0, p1)) < 0.0:  # the shorter arc
            p1 = -p1
        mix = (1.0 - a) * p0 + a * p1
        norm = float(np.linalg.norm(mix))
        q[s:s + 4] = mix / norm if norm > 0 else p0
    return q


def qpos_from_states(state: np.ndarray, *,
                     model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH) -> np.ndarray:
    """Generalized positions that pose the car model at kinematic states.

    For rendering a run of the ideal plant as the car, and for synthetic test runs: the
    chassis is put at the rear-axle pose ``(x, y, theta)`` at the model's ride height
    (``home`` keyframe), the knuckles at the Ackermann angles of ``psi``, and every wheel
    turned by the rear axle's travelled distance over the wheel radius.

    Parameters
    ----------
    state : ndarray, shape (N, 4)
        ``(x, y, theta, psi)`` [m, m, rad, rad].
    model_path : path-like
        The car's scene.

    Returns
    -------
    ndarray, shape (N, nq)
    """
    state = np.asarray(state, dtype=float)
    if state.ndim != 2 or state.shape[1] != 4 or not np.all(np.isfinite(state)):
        raise ConfigurationError(f"state must be finite, of shape (N, 4), got {state.shape}")
    model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    if model.nkey > 0:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    shape = CarShape.from_model(model)
    root = next((j for j in range(model.njnt)
                 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE), None)
    if root is None:
        raise ConfigurationError(f"the model {model_path} has no free joint to pose")
    q = np.tile(data.qpos, (state.shape[0], 1))
    adr = int(model.jnt_qposadr[root])
    x, y, th, psi = state.T
    q[:, adr], q[:, adr + 1] = x, y
    q[:, adr + 3], q[:, adr + 4:adr + 6], q[:, adr + 6] = np.cos(th / 2), 0.0, np.sin(th / 2)

    def joint(name: str) -> int | None:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        return int(model.jnt_qposadr[j]) if j >= 0 else None

    steer = np.array([shape.knuckles(float(p)) for p in psi])
    for name, col in (("front_left_steer", 0), ("front_right_steer", 1)):
        a = joint(name)
        if a is not None:
            q[:, a] = steer[:, col]
    step = np.diff(state[:, :2], axis=0)
    forward = np.sign(step[:, 0] * np.cos(th[:-1]) + step[:, 1] * np.sin(th[:-1]))
    travel = np.concatenate([[0.0], np.cumsum(forward * np.hypot(step[:, 0], step[:, 1]))])
    for wheel in ("rear_left", "rear_right", "front_left", "front_right"):
        a = joint(f"{wheel}_spin")
        if a is not None:
            q[:, a] = travel / shape.wheel_radius
    return q
