"""Magic-formula tyres for the MuJoCo car (``PhysicsConfig.tyre = "magic_formula"``).

MuJoCo has no tyre model: the shipped car's tangential tyre forces are its soft friction
constraint, which follows the kinematic car until Coulomb's cone. With this model the tyre
contacts keep only their normal force (``condim = 1``, set by :mod:`carsim.physics.model`)
and :meth:`MagicFormulaTyres.apply` puts the longitudinal and lateral forces of CommonRoad's
combined-slip magic formula (:func:`carsim.vehicle.tyres.forces`, the coefficients of the
single-track STD plant) on each wheel, once per physics step, between ``mj_step1`` and
``mj_step2``. The per-wheel arithmetic is :func:`wheel_step`, on plain floats, which
:mod:`carsim.fast.plant` compiles as it is (the compiled loop's tyre step, bit for bit).

Per wheel and step (``n`` the floor normal, taken as world ``z``: a flat floor):

* **Normal load** ``F_z``: the wheel's ``touch`` sensor, i.e. the contact solver's normal
  force of the *previous* step (acceleration-stage sensors keep their value through
  ``mj_step1``). One step of delay, against a contact time constant of at least two steps.
* **Wheel frame**: heading ``e_x = a x n / |a x n|`` (``a`` the spin axis of the wheel body),
  ``e_y = n x e_x``; the contact patch ``p = hub - r_c n`` with ``r_c`` the settled hub
  height above the contact point (``MujocoPlant.contact_radii``).
* **Patch velocity** of the wheel carrier (the wheel without its spin):
  ``v_p = v_hub + (omega_wheel - omega_spin a) x (p - hub)``, components ``u`` (along
  ``e_x``) and ``v`` (along ``e_y``). Slip velocity ``s = u - r_c omega_spin``.
* **Slips with a relaxation length** ``sigma`` (Pacejka's first-order transient tyre, the
  low-speed treatment): ``sigma dk/dt + |u| k = s`` and ``sigma dt_a/dt + |u| t_a = v``,
  integrated exactly over the step for the step's ``u``, ``s``, ``v``. In steady rolling
  ``k = s / |u|`` (CommonRoad's ``1 - R omega / u``) and ``t_a = v / |u| = tan(alpha)``;
  at standstill ``k`` and ``t_a`` are the patch's deflection over ``sigma``, so the forces
  are springs, not the singular ``s / u``, and the car can stop and reverse. Dividing by
  ``|u|`` (not ``u``) keeps each force against its slip when rolling backwards.
* **Carcass damping** (a Kelvin-Voigt carcass): the formula is evaluated at
  ``k + tau_c dk/dt`` and ``t_a + tau_c dt_a/dt`` (the rates from the relaxation equations),
  which damps the wheel-spin and lateral tyre modes at every speed, standstill included,
  and leaves every steady state, hence the steady tyre curve, untouched. ``tau_c`` gives the
  wheel-spin mode (the tyre's spring ``p_kx1 F_z / sigma`` against the wheel's spin inertia)
  the damping ratio :data:`DAMPING_RATIO` at the static load.
* **Forces** ``(F_x, F_y) = forces(k, atan(t_a), F_z)`` applied at ``p`` as
  ``xfrc_applied`` of the wheel body (the force at its centre of mass, the hub, plus the
  moment ``(p - hub) x F``, which carries the spin torque ``-r_c F_x``).

Why ``xfrc_applied`` and a relaxation length: the force is then exactly the formula's at
the measured slip, with nothing of MuJoCo's constraint mixed in (Gazebo's per-step
``solreffriction`` rescaling reproduces a slope, not a curve). The step is explicit, so the
tyre's stiffness must fit the timestep: the slips' gain to the slip velocity is at most
``h / sigma``, and the wheel-spin mode stays stable while
``h (h + tau_c) r_c^2 K_x / (sigma I_spin) < 2`` (``K_x = p_kx1 F_z``); :meth:`stability_margin`
reports it and the constructor refuses a relaxation length below :data:`MIN_MARGIN` of it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from carsim.errors import ConfigurationError
from carsim.mujoco_gl import mujoco
from carsim.physics.config import RELAXATION_PER_RADIUS, WHEELS, PhysicsConfig
from carsim.vehicle.params import TyreParams
from carsim.vehicle.presets import preset
from carsim.vehicle.tyres import Coefficients, forces_c, forces_constants

#: Smallest accepted stability margin of the explicit tyre step (:meth:`stability_margin`,
#: evaluated with half the car's weight on one wheel): 1 keeps the step stable up to twice
#: the static load of a wheel.
MIN_MARGIN = 1.0
#: Damping ratio of each wheel's spin mode on its tyre at the static load (sets ``tau_c``):
#: without it the mode rings undamped at standstill (the relaxed slip is a pure spring).
DAMPING_RATIO = 0.5
#: Below this ``|u| h / sigma`` the exact step's gain ``(1 - exp(-a)) / a`` uses its
#: two-term series (relative error below 1e-16 there).
_SERIES_BELOW = 1e-8


def spin_margin(h: float, sigma: float, radius: float, inertia: float, p_kx1: float,
                weight: float) -> float:
    """Stability margin of one wheel's explicit tyre step (see :meth:`MagicFormulaTyres.\
stability_margin`): timestep ``h`` [s], relaxation length ``sigma`` [m], hub height
    ``radius`` [m], spin inertia ``inertia`` [kg m^2], ``p_kx1`` [-], the car's ``weight`` [N].
    """
    per_load = radius * radius * p_kx1 / (sigma * inertia)  # [1/(s^2 N)]
    tau_c = 2.0 * DAMPING_RATIO / math.sqrt(per_load * 0.25 * weight)
    return 2.0 / (h * (h + tau_c) * per_load * 0.5 * weight)


def tyre_params(config: PhysicsConfig) -> TyreParams:
    """The magic-formula coefficients of ``config``: its preset's, friction replaced if set."""
    p = preset(config.tyre_preset).tyre
    if config.friction is not None:
        k = float(config.friction) / p.p_dy1
        p = dataclasses.replace(p, p_dy1=p.p_dy1 * k, p_dx1=p.p_dx1 * k)
    return p


class MagicFormulaTyres:
    """The four magic-formula tyres of one car; :meth:`apply` once per physics step.

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    config : PhysicsConfig
        ``tyre_preset``, ``friction``, ``tyre_relaxation``.
    wheel_bodies, vspin : tuple of 4 int
        Wheel body ids and spin-joint dof addresses, order :data:`WHEELS`.
    loads : tuple of 4 int
        ``sensordata`` addresses of the wheels' ``touch`` sensors.
    radii : sequence of 4 float
        Hub height above each contact point [m].

    Attributes
    ----------
    params : TyreParams
    relaxation : float
        Relaxation length ``sigma`` [m].
    damping : tuple of 4 float
        Carcass damping time ``tau_c`` of each wheel [s].
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: PhysicsConfig,
                 wheel_bodies: tuple[int, ...], vspin: tuple[int, ...],
                 loads: tuple[int, ...], radii: Sequence[float]) -> None:
        if len(loads) != len(WHEELS):
            raise ConfigurationError(
                "tyre = 'magic_formula' needs a touch sensor '<wheel>_load' on each of the"
                f" wheels {', '.join(WHEELS)} (the normal loads); the model has {len(loads)}")
        self.model, self.data = model, data
        self.params = tyre_params(config)
        self._bodies = tuple(int(b) for b in wheel_bodies)
        self._vspin = tuple(int(v) for v in vspin)
        self._joints = tuple(int(model.dof_jntid[v]) for v in self._vspin)
        self._loads = tuple(int(a) for a in loads)
        self._radii = tuple(float(r) for r in radii)
        r_mean = sum(self._radii) / len(self._radii)
        self.relaxation = (float(config.tyre_relaxation) if config.tyre_relaxation is not None
                           else RELAXATION_PER_RADIUS * r_mean)
        self._h = float(model.opt.timestep)
        #: carcass damping time tau_c per wheel [s]
        self.damping = tuple(2.0 * DAMPING_RATIO / w for w in self._spin_frequencies())
        self._damping_per_length = tuple(tc / self.relaxation for tc in self.damping)
        self._state = [[0.0, 0.0] for _ in WHEELS]
        self._last: list[tuple[float, ...]] = [(0.0,) * 5 for _ in WHEELS]
        self._vel = np.zeros(6)
        self._xfrc = data.xfrc_applied
        self._coef = forces_constants(self.params)
        margin = self.stability_margin()
        if margin < MIN_MARGIN:
            raise ConfigurationError(
                f"physics.tyre_relaxation = {self.relaxation:.3g} m is too short for the"
                f" explicit tyre step at timestep {self._h:g} s (stability margin"
                f" {margin:.3g} < {MIN_MARGIN:g}); use at least"
                f" {self.relaxation * MIN_MARGIN / margin:.3g} m or a smaller timestep")

    def _spin_stiffness(self, load: float) -> list[float]:
        """``r_i^2 K_x / (sigma I_i)`` of each wheel at normal load ``load`` [N] [1/s^2]."""
        m = self.model
        k_x = self.params.p_kx1 * load
        out = []
        for b, v, r in zip(self._bodies, self._vspin, self._radii, strict=True):
            axis = int(np.argmax(np.abs(m.jnt_axis[m.dof_jntid[v]])))
            inertia = float(m.body_inertia[b][axis]) + float(m.dof_armature[v])
            out.append(r * r * k_x / (self.relaxation * inertia))
        return out

    def _weight(self) -> float:
        m = self.model
        return float(np.sum(m.body_mass)) * float(np.linalg.norm(m.opt.gravity))

    def _spin_frequencies(self) -> list[float]:
        """Natural frequency of each wheel's spin mode at a quarter of the weight [rad/s]."""
        return [math.sqrt(k) for k in self._spin_stiffness(0.25 * self._weight())]

    @property
    def state(self) -> np.ndarray:
        """Per wheel: relaxed longitudinal slip ``k`` [-] and tangent of the slip angle [-],
        shape (4, 2) (a copy)."""
        return np.array(self._state)

    @property
    def last(self) -> np.ndarray:
        """Per wheel, of the last :meth:`apply`: ``F_z`` [N], ``kappa`` [-], ``alpha``
        [rad], ``F_x``, ``F_y`` [N] (wheel frame), shape (4, 5) (a copy)."""
        return np.array(self._last)

    def stability_margin(self) -> float:
        """``2 / max_i(h (h + tau_c) r_i^2 K_x / (sigma I_i))`` at half the weight on one
        wheel [-]: the explicit step is stable above 1."""
        h = self._h
        worst = max(h * (h + tc) * k for k, tc in
                    zip(self._spin_stiffness(0.5 * self._weight()), self.damping, strict=True))
        return 2.0 / worst if worst > 0.0 else math.inf

    def reset(self) -> None:
        """Relaxed slips to zero (a car placed rolling without slip), forces cleared."""
        self._state = [[0.0, 0.0] for _ in WHEELS]
        self._last = [(0.0,) * 5 for _ in WHEELS]
        for b in self._bodies:
            self._xfrc[b] = 0.0

    def apply(self) -> None:
        """Set each wheel's ``xfrc_applied`` for the coming ``mj_step2`` (state after step1)."""
        m, d = self.model, self.data
        hs = self._h / self.relaxation
        vel, obj = self._vel, mujoco.mjtObj.mjOBJ_BODY
        sd, qvel, xaxis = d.sensordata, d.qvel, d.xaxis
        xpos, xipos = d.xpos, d.xipos
        st, rec, xfrc, coef = self._state, self._last, self._xfrc, self._coef
        for i, b in enumerate(self._bodies):
            r = self._radii[i]
            mujoco.mj_objectVelocity(m, d, obj, b, vel, 0)
            wx, wy, _, vx, vy, _ = vel.tolist()
            ax, ay, _ = xaxis[self._joints[i]].tolist()  # spin axis, world
            ox, oy, oz = (xpos[b] - xipos[b]).tolist()
            slip = st[i]
            fz = sd[self._loads[i]].item()
            (slip[0], slip[1], kappa, alpha, fx, fy, f0, f1, f2, f3, f4, f5) = wheel_step(
                wx, wy, vx, vy, qvel[self._vspin[i]].item(), ax, ay, r, hs,
                self._damping_per_length[i], slip[0], slip[1], fz, ox, oy, oz, coef)
            xfrc[b] = (f0, f1, f2, f3, f4, f5)
            rec[i] = (fz, kappa, alpha, fx, fy)

    def constants(self) -> TyreConstants:
        """What the compiled tyre step reads of this model (:mod:`carsim.fast.plant`)."""
        return TyreConstants(self._bodies, self._vspin, self._joints, self._loads, self._radii,
                             self._damping_per_length, self._h / self.relaxation, self._coef)

    def restore(self, state: np.ndarray, last: np.ndarray) -> None:
        """Set :attr:`state` (4, 2) and :attr:`last` (4, 5), e.g. after a compiled run."""
        self._state = [[float(v) for v in row] for row in state]
        self._last = [tuple(float(v) for v in row) for row in last]


class TyreConstants(NamedTuple):
    """The tyre step's constants, per wheel in :data:`WHEELS` order: ``bodies`` wheel body
    ids, ``vspin`` spin dof addresses, ``joints`` their joints, ``loads`` touch-sensor
    addresses, ``radii`` hub heights [m], ``damping`` ``tau_c / sigma`` [s/m]; ``hs`` the
    timestep over the relaxation length [s/m]; ``coef`` the formula's coefficients with its
    per-preset constants (:func:`carsim.vehicle.tyres.forces_constants`)."""

    bodies: tuple[int, ...]
    vspin: tuple[int, ...]
    joints: tuple[int, ...]
    loads: tuple[int, ...]
    radii: tuple[float, ...]
    damping: tuple[float, ...]
    hs: float
    coef: Coefficients


def wheel_step(wx: float, wy: float, vx: float, vy: float, spin: float, ax: float, ay: float,
               r: float, hs: float, c: float, k0: float, t0: float, fz: float, ox: float,
               oy: float, oz: float, coef: Coefficients) -> tuple[float, ...]:
    """One wheel's tyre step on plain floats (the Python loop's and, compiled, the fast loop's).

    Parameters
    ----------
    wx, wy, vx, vy : float
        World x, y angular [rad/s] and linear [m/s] velocity of the wheel body at its origin
        (``mj_objectVelocity``, world frame).
    spin : float
        Spin rate of the wheel joint [rad/s].
    ax, ay : float
        World x, y of the (unit) spin axis; their norm is ``sqrt(ax^2 + ay^2)`` in both
        loops (within an ulp of ``hypot``, whose numba version is libm's, not CPython's).
    r : float
        Hub height above the contact point [m].
    hs : float
        Timestep over the relaxation length [s/m].
    c : float
        Carcass damping time over the relaxation length [s/m].
    k0, t0 : float
        Relaxed slips before the step [-].
    fz : float
        Normal load [N].
    ox, oy, oz : float
        Body origin minus centre of mass, world [m].
    coef : Coefficients
        :func:`carsim.vehicle.tyres.forces_constants` of the tyre.

    Returns
    -------
    tuple of 12 float
        ``k, t`` the relaxed slips after the step, ``kappa, alpha`` [-, rad], ``fx, fy``
        (wheel frame) [N], and the six ``xfrc_applied`` entries (force [N], moment [N m]).
    """
    norm = math.sqrt(ax * ax + ay * ay)
    ex, ey = ay / norm, -ax / norm  # a x z, normalised; e_y = (-ey, ex)
    # carrier angular velocity x (-r z): (-r w_y, r w_x, 0)
    cwx, cwy = wx - spin * ax, wy - spin * ay
    pvx, pvy = vx - r * cwy, vy + r * cwx
    u = pvx * ex + pvy * ey
    v = -pvx * ey + pvy * ex
    s = u - r * spin
    speed = abs(u)
    a = speed * hs
    em = math.expm1(-a)
    decay = 1.0 + em  # exp(-a) to within 1.1e-16, one libm call fewer
    gain = hs * ((-em / a) if a > _SERIES_BELOW else 1.0 - 0.5 * a)
    k = k0 * decay + s * gain
    t = t0 * decay + v * gain
    kappa = k + c * (s - speed * k)
    alpha = math.atan(t + c * (v - speed * t))
    if fz > 0.0:
        fx, fy = forces_c(kappa, alpha, fz, coef)
    else:
        fx = fy = 0.0
    wfx, wfy = fx * ex - fy * ey, fx * ey + fy * ex
    # moment of the force at the patch about the body's centre of mass
    oz -= r
    return (k, t, kappa, alpha, fx, fy, wfx, wfy, 0.0, -oz * wfy, oz * wfx, ox * wfy - oy * wfx)


def make_tyres(model: mujoco.MjModel, data: mujoco.MjData, config: PhysicsConfig,
               wheel_bodies: tuple[int, ...], vspin: tuple[int, ...], loads: tuple[int, ...],
               radii: Sequence[float]) -> MagicFormulaTyres | None:
    """The tyre model of ``config``: None for MuJoCo's contact tyres (nothing to apply)."""
    if config.tyre == "contact":
        return None
    return MagicFormulaTyres(model, data, config, wheel_bodies, vspin, loads, radii)


__all__ = ["MIN_MARGIN", "MagicFormulaTyres", "TyreConstants", "make_tyres", "tyre_params",
           "wheel_step"]
