"""Failure detection of the MuJoCo plant: each raises :class:`~carsim.errors.SimulationError`
with the time and the cause.

* MuJoCo warnings (non-finite state, full contact buffer, ...): :func:`warning_text`;
* non-finite measurements and a chassis tilted beyond ``tilt_limit``: :func:`check_pose`;
* a wheel out of contact with the floor longer than ``airborne_limit``, the chassis touching
  the floor: :class:`ContactWatch` (the per-step loop calls it only when the contact count
  is unusual).

Before any step, :func:`check_steering_servo` refuses (:class:`ConfigurationError`) servo
gains that the explicit integrator cannot integrate stably: such a servo oscillates without
any MuJoCo warning, and the run would go on with a wrong steering.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from carsim.errors import ConfigurationError, SimulationError
from carsim.mujoco_gl import mujoco
from carsim.physics.config import WHEELS


def warning_text(data: mujoco.MjData) -> str:
    """The MuJoCo warnings counted in ``data``, with what they usually mean."""
    info = data.warning.lastinfo
    items = [f"{mujoco.mjtWarning(i).name} x{int(n)} (last info {int(info[i])})"
             for i, n in enumerate(data.warning.number) if n]
    return ("warnings " + ", ".join(items)
            + " -- non-finite or huge state (info = DOF index), or a full contact /"
            " constraint buffer (info = size); MuJoCo has reset the state")


def check_pose(t: float, blk: Sequence[float], cos_tilt: float, tilt_limit: float) -> None:
    """Raise if the measurement block ``blk`` is not finite or the chassis tilts too far.

    Parameters
    ----------
    t : float
        Time of the block [s].
    blk : sequence of float
        Measurement sensor block; ``blk[10]`` is the vertical component of the chassis z
        axis.
    cos_tilt, tilt_limit : float
        ``cos(tilt_limit)`` [-] and the limit itself [rad].
    """
    if not all(math.isfinite(v) for v in blk):
        raise SimulationError(t, f"non-finite sensor values {list(blk)}")
    zz = blk[10]
    if zz < cos_tilt:
        raise SimulationError(
            t, f"the car is tipping over: chassis tilt {math.degrees(math.acos(zz)):.1f} deg"
            f" exceeds tilt_limit {math.degrees(tilt_limit):.1f} deg")


class ContactWatch:
    """Airborne wheels and chassis-floor contacts, from MuJoCo's contact list.

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    tyres : tuple of 4 int
        Tyre geom ids, order :data:`WHEELS`.
    chassis_geoms : frozenset of int
        Colliding geoms of the car other than the tyres.
    airborne_limit : float
        Longest time a wheel may be out of contact [s].
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, tyres: tuple[int, ...],
                 chassis_geoms: frozenset[int], airborne_limit: float) -> None:
        self.model, self.data = model, data
        self.tyres = tyres
        self.chassis_geoms = chassis_geoms
        self.airborne_limit = airborne_limit
        self.timestep = float(model.opt.timestep)
        self.limit_steps = max(1, int(math.floor(airborne_limit / self.timestep + 1e-9)))
        self.air = [0] * len(tyres)

    def reset(self) -> None:
        """Forget the airborne counts (every wheel on the floor)."""
        self.air = [0] * len(self.tyres)

    def check(self, t: float) -> bool:
        """Count the physics step that ended at ``t`` [s]; True if a wheel is airborne.

        Raises
        ------
        SimulationError
            If the chassis touches the floor or a wheel has been airborne longer than
            ``airborne_limit``.
        """
        d = self.data
        geoms = d.contact.geom[:d.ncon]
        present = set(geoms.ravel().tolist())
        hit = present & self.chassis_geoms
        if hit:
            names = sorted(self.model.geom(g).name for g in hit)
            raise SimulationError(t, f"the chassis touches the floor (geoms {names})")
        any_air = False
        for i, g in enumerate(self.tyres):
            if g in present:
                self.air[i] = 0
            else:
                self.air[i] += 1
                any_air = True
                if self.air[i] > self.limit_steps:
                    raise SimulationError(
                        t, f"wheel {WHEELS[i]} has been out of contact with the floor for"
                        f" {self.air[i] * self.timestep:.3f} s (airborne_limit"
                        f" {self.airborne_limit:g} s)")
        return any_air


def check_steering_servo(model: mujoco.MjModel, data: mujoco.MjData, key: int, actuator: int,
                         dof: int) -> None:
    """Refuse a knuckle position servo that explicit (Euler) integration makes unstable.

    Symplectic Euler on ``I q'' = -kp q - kv q'`` is stable exactly when ``h kv / I < 2`` and
    ``h^2 kp / I + 2 h kv / I < 4`` (the eigenvalues of its one-step map), with ``h`` the
    timestep and ``I`` the effective inertia of the knuckle about its kingpin,
    ``1 / (M^-1)_kk`` at the ``home`` pose (the shipped car: 0.00703 kg m^2, ratios 0.85
    and 1.75). Checked only under the Euler integrator, where the servo's damping is
    explicit (the implicit ones integrate it implicitly).

    Raises
    ------
    ConfigurationError
        Naming ``physics.steer_kv`` or ``physics.steer_kp``, the ratio and the largest
        stable value at this timestep.
    """
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        return
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    unit = np.zeros((1, model.nv))
    unit[0, dof] = 1.0
    inv = np.zeros((1, model.nv))
    mujoco.mj_solveM(model, data, inv, unit)
    inertia = 1.0 / float(inv[0, dof])
    act = model.actuator(actuator)
    kp, kv = float(act.gainprm[0]), -float(act.biasprm[2])
    h = float(model.opt.timestep)
    damping, stiffness = h * kv / inertia, h * h * kp / inertia
    where = (f"under the Euler integrator at timestep {h:g} s (I = {inertia:.4g} kg m^2, the"
             f" knuckle's inertia about its kingpin)")
    if not damping < 2.0:
        raise ConfigurationError(
            f"physics.steer_kv = {kv:g} N m s/rad makes the steering servo unstable {where}:"
            f" h kv / I = {damping:.3g} must be < 2; use steer_kv below"
            f" {2.0 * inertia / h:.4g} N m s/rad or a smaller timestep")
    if not stiffness + 2.0 * damping < 4.0:
        raise ConfigurationError(
            f"physics.steer_kp = {kp:g} N m/rad makes the steering servo unstable {where}:"
            f" h^2 kp / I + 2 h kv / I = {stiffness + 2.0 * damping:.3g} must be < 4; use"
            f" steer_kp below {(4.0 - 2.0 * damping) * inertia / (h * h):.4g} N m/rad or a"
            " smaller timestep")
