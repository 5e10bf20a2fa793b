"""Compiled per-step and per-period functions of the MuJoCo plant (both steering variants).

Transcriptions of :class:`carsim.physics.MujocoPlant`'s ``_run`` (with the magic-formula
tyres' ``apply``: :func:`tyre_step`, over the very :func:`carsim.physics.tyres.wheel_step`
and :mod:`carsim.vehicle.tyres` formulas, compiled), ``_check_contacts``,
``_finish``, ``_measure``, ``true_state`` and ``diagnostics``, operation for operation, over
named records: the plant's constants (:class:`PlantConstants`), its mutable state (a
:data:`PLANT_STATE` record) and the raw MuJoCo views of :mod:`carsim.fast.mjbind`. Each
function returns a status code instead of raising; :mod:`carsim.fast.loop` hands any
failure to the Python loop.

The ``"linkage"`` variant (:class:`carsim.physics.linkage.LinkagePlant`: the steering hooks
``_read_block``, ``_psi_of``, ``_sensor_psi``, ``_true_psi``) is the flag ``pc.linkage``:
the functions branch on it (once per step in the per-step loop, once per period elsewhere).
The per-step targets and the inverse Ackermann map are the Python plant's own functions
(:mod:`carsim.physics.steps`, :func:`carsim.ackermann.bicycle_angle`), compiled. The
linkage variant's steering measurement is the column sensor ``sd[pc.s6]``, which stands
for entry 6 of every measurement block (for the servo variant ``pc.s6`` is that entry
itself, the left knuckle sensor), and its true steering angle ``qpos[pc.qsteer]``.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple, TypeVar, get_type_hints

import numpy as np

from carsim import ackermann
from carsim.fast.guard import STEP_OK, guarded_step21
from carsim.fast.jit import jit as _jit
from carsim.fast.jit import jit_inline as _jit_inline
from carsim.fast.jit import jit_with as _jit_with
from carsim.physics import steps
from carsim.physics import tyres as _ptyres
from carsim.vehicle import tyres as _vtyres

_TWO_PI = 2.0 * math.pi

#: Status codes of the compiled functions (anything but OK sends the run to Python).
(OK, ERR_CONTACT, ERR_WARNING, ERR_POSE, ERR_CONTROLLER, ERR_STATE, ERR_REFERENCE,
 ERR_MUJOCO) = range(8)
STATUS_TEXT = ("ok", "contact check failed", "MuJoCo warning", "non-finite or tilted pose",
               "controller singular", "non-finite true state", "reference out of range",
               "MuJoCo error")

#: Diagnostics in the order the compiled loop writes them (MujocoPlant.diagnostics keys).
DIAG_NAMES = ("speed", "lateral_slip", "front_slip", "yaw_rate", "psi", "psi_cmd",
              "steer_error", "speed_cmd", "wheel_speed", "drive_slip", "drive_torque", "tilt",
              "min_wheel_load")

class PlantConstants(NamedTuple):
    """The plant's constants as the compiled functions read them (from :class:`LoopConstants`).

    Floats: ``dt`` timestep [s], ``inv_r`` 1 / drive radius [1/m], ``c`` half-track ratio,
    ``ff`` servo feed-forward [s], ``tff``, ``lead`` drive feed-forward and lead [s],
    ``pmax`` the car's steering limit [rad], ``cos_tilt`` cosine of the tilt limit,
    ``drive_r`` drive radius [m], ``sx, sy, st, sp`` noise of x, y [m], theta, psi [rad];
    ``noisy`` any noise. Ints (MuJoCo addresses and ids): ``ia`` drive, ``il, ir`` knuckle
    servos (both the column servo in the linkage variant), ``nw`` tyres, ``qr`` chassis free
    joint, ``qk0, qk1`` knuckle joints, ``blk`` measurement block, ``iv, ifv, ig, idiff,
    idrive`` diagnostic sensors, ``air_steps`` airborne limit [steps], ``nloads`` wheel load
    sensors (0 or 4), ``loads`` their addresses, ``lat`` latency [steps]; ``linkage`` the
    steering-column variant, ``s6`` the sensordata address of measurement block entry 6
    (the column's sensor in the linkage variant), ``qsteer`` the column's qpos (linkage; 0
    otherwise).

    numba passes it as a struct of constants: a named field costs what a constant index
    into an array costs.
    """

    dt: float
    inv_r: float
    c: float
    ff: float
    tff: float
    lead: float
    pmax: float
    cos_tilt: float
    drive_r: float
    sx: float
    sy: float
    st: float
    sp: float
    noisy: bool
    ia: int
    il: int
    ir: int
    nw: int
    qr: int
    qk0: int
    qk1: int
    blk: int
    iv: int
    ifv: int
    ig: int
    idiff: int
    idrive: int
    air_steps: int
    nloads: int
    loads: tuple[int, int, int, int]
    lat: int
    linkage: bool
    s6: int
    qsteer: int


#: A numpy structured scalar (numba's ``Record``), fields read and written by name: the
#: element of a one-element :data:`PLANT_STATE` or ``CONTROLLER_STATE`` array.
Record = Any

R = TypeVar("R", bound=tuple[Any, ...])


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def make_record(cls: type[R], **values: Any) -> R:
    """``cls(**values)``, each value converted to its field's annotated type.

    A field of :class:`PlantConstants` or :class:`~carsim.fast.control.ControllerConstants`
    has one numba type whatever Python number it is given (an ``int`` for a ``float``
    field would compile another specialisation); a missing or unknown field raises.
    """
    out = {}
    for name, kind in _field_types(cls).items():
        if name not in values:
            raise TypeError(f"{cls.__name__}: no value for field {name!r}")
        v = values.pop(name)
        out[name] = kind(v) if kind in (float, int, bool) else tuple(int(x) for x in v)
    if values:
        raise TypeError(f"{cls.__name__}: unknown fields {sorted(values)}")
    return cls(**out)


#: The plant's run state the compiled functions advance: one record (``np.zeros(1, dtype=
#: PLANT_STATE)[0]`` in numba; its fields are written in place). ``heading``,
#: ``meas_theta``: unwrapped headings of the sensors and of the sensor model [rad];
#: ``cmd_speed``, ``cmd_psi``: the diagnostics' commanded speed and steering; ``lu1`` ...
#: ``lm``: the last command ``(u1, p1, mu1, w, mu2, M)``, ``has_last`` set with it and
#: ``last_n`` its length [steps]; ``nstep`` physics steps since the reset, ``airborne`` and
#: ``air`` the contact watch, ``noise_i`` the next row of the noise draws; ``psi_blk`` the
#: steering angle of the sensors now when ``psi_ok`` is set; ``tanh_arg``/``tanh_val``: the
#: last tanh the diagnostics evaluated (argument, value), which the law needs again at the
#: same instant when the compensator's w is that argument (any pair written together is
#: valid at any later instant, the zeros of a fresh record too).
PLANT_STATE = np.dtype([
    ("heading", "f8"), ("cmd_speed", "f8"), ("cmd_psi", "f8"), ("lu1", "f8"), ("lp1", "f8"),
    ("lmu1", "f8"), ("lw", "f8"), ("lmu2", "f8"), ("lm", "f8"), ("meas_theta", "f8"),
    ("psi_blk", "f8"), ("tanh_arg", "f8"), ("tanh_val", "f8"), ("nstep", "i8"),
    ("airborne", "i8"), ("has_last", "i8"), ("last_n", "i8"), ("air", "i8", (4,)),
    ("noise_i", "i8"), ("psi_ok", "i8"), ("tslip", "f8", (4, 2)), ("tlast", "f8", (4, 5)),
], align=True)
#: ``tslip``, ``tlast``: the magic-formula tyres' relaxed slips and last record
#: (:attr:`carsim.physics.tyres.MagicFormulaTyres.state` and ``last``; zeros without them).


class TyreStepConstants(NamedTuple):
    """:class:`carsim.physics.tyres.TyreConstants` for the compiled tyre step, ``on`` unset
    (and all zeros) for MuJoCo's contact tyres: one numba type for both."""

    on: bool
    bodies: tuple[int, int, int, int]
    vspin: tuple[int, int, int, int]
    joints: tuple[int, int, int, int]
    loads: tuple[int, int, int, int]
    radii: tuple[float, float, float, float]
    damping: tuple[float, float, float, float]
    hs: float
    coef: tuple[float, ...]
    root: int


def tyre_step_constants(tc: _ptyres.TyreConstants | None,
                        root: int = 0) -> TyreStepConstants:
    """The compiled step's constants of a plant's tyres (``None``: contact tyres); ``root``
    the wheels' root body (``body_rootid``, the chassis)."""
    n = _vtyres.B_Y0 + 1  # the coefficients and their zero-camber constants
    if tc is None:
        z, zf = (0, 0, 0, 0), (0.0, 0.0, 0.0, 0.0)
        return TyreStepConstants(False, z, z, z, z, zf, zf, 0.0, (0.0,) * n, 0)
    if len(tc.coef) != n or any(len(v) != 4 for v in tc[:6]):
        raise ValueError(f"carsim.fast: tyre constants of {len(tc.bodies)} wheels and"
                         f" {len(tc.coef)} coefficients; the compiled step reads 4 and {n}"
                         " (carsim.vehicle.tyres.forces_constants)")

    def ints(v: tuple[int, ...]) -> tuple[int, int, int, int]:
        return int(v[0]), int(v[1]), int(v[2]), int(v[3])

    def floats(v: tuple[float, ...]) -> tuple[float, float, float, float]:
        return float(v[0]), float(v[1]), float(v[2]), float(v[3])

    return TyreStepConstants(True, ints(tc.bodies), ints(tc.vspin), ints(tc.joints),
                             ints(tc.loads), floats(tc.radii), floats(tc.damping),
                             float(tc.hs), tuple(float(x) for x in tc.coef), int(root))


# One source with the Python tyre step (MagicFormulaTyres.apply): these very functions.
# Inlined in numba IR: one function per tyre step, no call passing the coefficient tuple.
_shape = _jit_inline(_vtyres._shape)
_cos_atan = _jit_inline(_vtyres._cos_atan)
forces_c = _jit_with(_vtyres.forces_c, inline=True, _shape=_shape, _cos_atan=_cos_atan)
wheel_step = _jit_with(_ptyres.wheel_step, inline=True, forces_c=forces_c)


@_jit_inline
def body_velocity(cvel: np.ndarray, scom: np.ndarray, xpos: np.ndarray, b: int,
                  root: int) -> tuple[float, float, float, float]:
    """World x, y of the angular [rad/s] and linear [m/s] velocity of body ``b`` at its
    origin: ``mj_objectVelocity(mjOBJ_BODY, b, flg_local=0)`` entries 0, 1, 3, 4, by its
    operations (``mju_transformSpatial`` of ``cvel`` from the root's ``subtree_com``)."""
    d0 = xpos[b, 0] - scom[root, 0]
    d1 = xpos[b, 1] - scom[root, 1]
    d2 = xpos[b, 2] - scom[root, 2]
    wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
    return wx, wy, cvel[b, 3] - (d1 * wz - d2 * wy), cvel[b, 4] - (d2 * wx - d0 * wz)


@_jit_inline
def tyre_step(tc: TyreStepConstants, ps: Record, sd: np.ndarray, qvel: np.ndarray,
              xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray, xfrc: np.ndarray,
              cvel: np.ndarray, scom: np.ndarray) -> None:
    """:meth:`MagicFormulaTyres.apply`: each wheel's ``xfrc_applied`` (state after step1).

    The wheel's velocity is ``mj_objectVelocity(body, world frame)`` as MuJoCo computes it
    from ``cvel`` (at the root's ``subtree_com``): the angular part copied, the linear part
    ``v - (xpos - subtree_com) x w`` (``mju_transformSpatial``, the same operations).
    """
    slip, last = ps.tslip, ps.tlast
    rt = tc.root
    for i in range(4):
        b, j = tc.bodies[i], tc.joints[i]
        wx, wy, vx, vy = body_velocity(cvel, scom, xpos, b, rt)
        ax, ay = xaxis[j, 0], xaxis[j, 1]
        fz = sd[tc.loads[i]]
        (k, t, kappa, alpha, fx, fy, f0, f1, f2, f3, f4, f5) = wheel_step(
            wx, wy, vx, vy, qvel[tc.vspin[i]], ax, ay, tc.radii[i], tc.hs,
            tc.damping[i], slip[i, 0], slip[i, 1], fz, xpos[b, 0] - xipos[b, 0],
            xpos[b, 1] - xipos[b, 1], xpos[b, 2] - xipos[b, 2], tc.coef)
        slip[i, 0], slip[i, 1] = k, t
        xfrc[b, 0], xfrc[b, 1], xfrc[b, 2] = f0, f1, f2
        xfrc[b, 3], xfrc[b, 4], xfrc[b, 5] = f3, f4, f5
        last[i, 0], last[i, 1], last[i, 2], last[i, 3], last[i, 4] = fz, kappa, alpha, fx, fy


@_jit_inline
def check_contacts(ncon: int, contacts: np.ndarray, cst: int, cgeom: int, tyres: np.ndarray,
                   chassis: np.ndarray, air: np.ndarray, air_steps: int) -> tuple[int, bool]:
    """:meth:`MujocoPlant._check_contacts`: ``(status, any wheel airborne)``."""
    for i in range(ncon):
        for j in range(2):
            g = contacts[i * cst + cgeom + j]
            if g >= 0 and chassis[g]:
                return ERR_CONTACT, False
    any_air = False
    for w in range(tyres.shape[0]):
        g = tyres[w]
        present = False
        for i in range(ncon):
            if contacts[i * cst + cgeom] == g or contacts[i * cst + cgeom + 1] == g:
                present = True
                break
        if present:
            air[w] = 0
        else:
            air[w] += 1
            any_air = True
            if air[w] > air_steps:
                return ERR_CONTACT, True
    return OK, any_air


# One source with the Python per-step loop (MujocoPlant._run): these very functions.
drive_target = _jit(steps.drive_target)
servo_targets = _jit(steps.servo_targets)
linkage_targets = _jit(steps.linkage_targets)
# One source with the Python plant's measurement, ground truth and diagnostics.
bicycle_angle = _jit(ackermann.bicycle_angle)


@_jit_inline
def servo_period(mp: int, dp: int, ctrl: np.ndarray, ncon: np.ndarray, contacts: np.ndarray,
                 cst: int, cgeom: int, tyres: np.ndarray, chassis: np.ndarray,
                 pc: PlantConstants, ps: Record, sd: np.ndarray, ring: np.ndarray, u1: float,
                 p1: float, mu1: float, w: float, mu2: float, M: float, n: int,
                 tc: TyreStepConstants, qvel: np.ndarray, xaxis: np.ndarray, xpos: np.ndarray,
                 xipos: np.ndarray, xfrc: np.ndarray, cvel: np.ndarray,
                 scom: np.ndarray) -> int:
    """:meth:`MujocoPlant._run` for one command over ``n`` physics steps; a status.

    With magic-formula tyres (``tc.on``) :func:`tyre_step` before each ``mj_step2``.

    The linkage variant's when ``pc.linkage`` is set. With latency, the measurement block
    of every step goes into the ring buffer ``ring`` (entry 6 the steering column's sensor
    in the linkage variant).
    """
    dt, inv_r, c, ff = pc.dt, pc.inv_r, pc.c, pc.ff
    pmax = pc.pmax
    ia, il, ir, nw = pc.ia, pc.il, pc.ir, pc.nw
    d0, d1, d2 = drive_target(u1, p1, mu1, pc.lead, pc.tff)
    air = ps.airborne != 0
    lat, blk, nring = pc.lat, pc.blk, ring.shape[0]
    lk, s6 = pc.linkage, pc.s6
    ps.psi_ok = 0
    for k in range(n):
        tau = (k + 0.5) * dt
        if lk:
            ctrl[ia], ctrl[il] = linkage_targets(tau, d0, d1, d2, inv_r, M, w, mu2, ff, pmax)
        else:
            ctrl[ia], ctrl[il], ctrl[ir] = servo_targets(tau, d0, d1, d2, inv_r, M, w, mu2,
                                                         ff, pmax, c)
        if tc.on:
            tyre_step(tc, ps, sd, qvel, xaxis, xpos, xipos, xfrc, cvel, scom)
        if guarded_step21(mp, dp) != STEP_OK:
            return ERR_MUJOCO
        nc = ncon[0]
        if nc != nw or air:
            st, air = check_contacts(nc, contacts, cst, cgeom, tyres, chassis, ps.air,
                                     pc.air_steps)
            if st != OK:
                ps.airborne = 1 if air else 0
                return st
        if lat:
            row = (ps.nstep + k + 1) % nring
            for i in range(11):
                ring[row, i] = sd[blk + i]
            if lk:
                ring[row, 6] = sd[s6]
    ps.airborne = 1 if air else 0
    return OK


@_jit_inline
def _no_tyre_step(tc: TyreStepConstants, ps: Record, sd: np.ndarray, qvel: np.ndarray,
                  xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray, xfrc: np.ndarray,
                  cvel: np.ndarray, scom: np.ndarray) -> None:
    """:func:`tyre_step` of MuJoCo's contact tyres: nothing (``tc.on`` is unset)."""


#: :func:`servo_period` for MuJoCo's contact tyres only (``tc.on`` unset): the same source
#: without the magic-formula tyre step compiled in. A contact-tyre run compiles (and loads)
#: only this much: the tyre step is most of the compiled loop's code.
servo_period_contact = _jit_with(servo_period.py_func, inline=True,
                                 name="servo_period_contact", tyre_step=_no_tyre_step)


@_jit
def servo_profile(pc: PlantConstants, cmds: np.ndarray, M: float, n: int,
                  out: np.ndarray) -> None:
    """The actuator controls the per-step loop applies for logged commands, without stepping.

    ``cmds`` (P, 5) rows ``(u1, p1, w, mu1, mu2)`` as in :func:`closed_loop`'s log, ``M``
    the controller's steering limit [rad]; ``out`` (P * n, 3) gets ``(drive, left, right)``
    of every physics step (for a ``rollout`` replay): the targets of actuators
    ``pc.ia``, ``pc.il``, ``pc.ir`` (in the linkage variant ``left`` and
    ``right`` are both the column target).
    """
    dt, inv_r, c, ff, pmax = pc.dt, pc.inv_r, pc.c, pc.ff, pc.pmax
    lk = pc.linkage
    for j in range(cmds.shape[0]):
        u1, p1, w, mu1, mu2 = cmds[j, 0], cmds[j, 1], cmds[j, 2], cmds[j, 3], cmds[j, 4]
        d0, d1, d2 = drive_target(u1, p1, mu1, pc.lead, pc.tff)
        for k in range(n):
            tau = (k + 0.5) * dt
            r = j * n + k
            if lk:
                out[r, 0], out[r, 1] = linkage_targets(tau, d0, d1, d2, inv_r, M, w, mu2, ff,
                                                       pmax)
                out[r, 2] = out[r, 1]
            else:
                out[r, 0], out[r, 1], out[r, 2] = servo_targets(tau, d0, d1, d2, inv_r, M, w,
                                                                mu2, ff, pmax, c)


@_jit_inline
def same_bits(a: float, b: float) -> bool:
    """``a`` and ``b`` are the same float (``-0.0`` is not ``0.0``; NaN is not NaN).

    A function of one of them gives the other's result when this holds, so a value
    computed once can stand for the second call.
    """
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


@_jit_inline
def tanh_reusing(x: float, arg: float, val: float) -> float:
    """``tanh(x)``, taken from ``val = tanh(arg)`` when ``x`` is ``arg`` (:func:`same_bits`)."""
    return val if same_bits(x, arg) else math.tanh(x)


@_jit_inline
def measure(x: float, y: float, ax: float, ay: float, psi: float, pc: PlantConstants,
            ps: Record, normals: np.ndarray) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant._measure` of a sensor block: ``(x, y, theta, psi)``.

    The block's entries 0, 1 (``x``, ``y`` [m]) and 3, 4 (``ax``, ``ay``: the heading axis),
    passed as floats (a view of the block would cost reference counting every period), and
    ``psi`` [rad], its steering angle (``MujocoPlant._psi_of``), computed by the caller. The
    noise is the next row of ``normals``, drawn beforehand from the plant's generator
    (``standard_normal((N, 4))`` gives the same stream as N draws of 4).
    """
    mt = ps.meas_theta
    mt += (math.atan2(ay, ax) - mt + math.pi) % (2.0 * math.pi) - math.pi
    ps.meas_theta = mt
    theta = mt
    if pc.noisy:
        j = ps.noise_i
        ps.noise_i = j + 1
        x += pc.sx * normals[j, 0]
        y += pc.sy * normals[j, 1]
        theta += pc.st * normals[j, 2]
        psi += pc.sp * normals[j, 3]
    return x, y, theta, psi


@_jit_inline
def finish(sd: np.ndarray, warnings: np.ndarray, pc: PlantConstants,
           ps: Record, ring: np.ndarray, normals: np.ndarray, u1: float,
           p1: float, mu1: float, w: float, mu2: float, M: float,
           n: int) -> tuple[int, float, float, float, float]:
    """:meth:`MujocoPlant._finish`: checks and the measurement ``(status, x, y, theta, psi)``."""
    ps.nstep += n
    ps.has_last = 1
    ps.last_n = n
    ps.lu1, ps.lp1, ps.lmu1 = u1, p1, mu1
    ps.lw, ps.lmu2, ps.lm = w, mu2, M
    for i in range(warnings.shape[0]):
        if warnings[i] != 0:
            return ERR_WARNING, 0.0, 0.0, 0.0, 0.0
    a, s6 = pc.blk, pc.s6
    lk = pc.linkage
    # The block as the plant reads it: entry 6 is sd[s6] (sd[a + 6] in the servo variant).
    tot = 0.0
    for i in range(11):
        tot += sd[s6 if i == 6 else a + i]
    if not math.isfinite(tot) or sd[a + 10] < pc.cos_tilt:
        for i in range(11):
            if not math.isfinite(sd[s6 if i == 6 else a + i]):
                return ERR_POSE, 0.0, 0.0, 0.0, 0.0
        if sd[a + 10] < pc.cos_tilt:
            return ERR_POSE, 0.0, 0.0, 0.0, 0.0
    h = ps.heading
    h = h + ((math.atan2(sd[a + 4], sd[a + 3]) - h + math.pi) % _TWO_PI - math.pi)
    ps.heading = h
    lat = pc.lat
    if lat:
        s = ps.nstep - lat
        r = 0 if s <= 0 else s % (lat + 1)  # entry 6 of a row: already the column (linkage)
        psi = ring[r, 6] if lk else bicycle_angle(ring[r, 6], ring[r, 7], pc.c)
        x, y, th, psi = measure(ring[r, 0], ring[r, 1], ring[r, 3], ring[r, 4], psi, pc, ps,
                                normals)
        return OK, x, y, th, psi
    psi = sd[s6] if lk else bicycle_angle(sd[a + 6], sd[a + 7], pc.c)
    if pc.noisy:
        x, y, th, psi = measure(sd[a], sd[a + 1], sd[a + 3], sd[a + 4], psi, pc, ps,
                                normals)
        return OK, x, y, th, psi
    ps.meas_theta = h
    ps.psi_blk = psi
    ps.psi_ok = 1
    return OK, sd[a], sd[a + 1], h, psi


@_jit_inline
def true_state(qpos: np.ndarray, sd: np.ndarray, pc: PlantConstants,
               ps: Record) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant.true_state`.

    Servo variant: the steering angle is that of the knuckle sensors, computed by
    :func:`finish`, when the sensors read the very knuckle angles of ``qpos`` (no noise, no
    latency): same inputs, same result, one evaluation. Linkage variant: the column's
    ``qpos``.
    """
    qr = pc.qr
    x, y = qpos[qr], qpos[qr + 1]
    qw, qx, qy, qz = qpos[qr + 3], qpos[qr + 4], qpos[qr + 5], qpos[qr + 6]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    h = ps.heading
    theta = h + ((yaw - h + math.pi) % _TWO_PI - math.pi)
    if pc.linkage:
        return x, y, theta, qpos[pc.qsteer]
    dl, dr, a = qpos[pc.qk0], qpos[pc.qk1], pc.blk
    if ps.psi_ok and same_bits(dl, sd[a + 6]) and same_bits(dr, sd[a + 7]):
        return x, y, theta, ps.psi_blk
    return x, y, theta, bicycle_angle(dl, dr, pc.c)


@_jit_inline
def diagnostics(sd: np.ndarray, pc: PlantConstants, ps: Record, out: np.ndarray,
                k: int) -> None:
    """:meth:`MujocoPlant.diagnostics` into column ``k`` of ``out`` (rows :data:`DIAG_NAMES`)."""
    iv, ifv, ig, a = pc.iv, pc.ifv, pc.ig, pc.blk
    vx, vy = sd[iv], sd[iv + 1]
    fvx, fvy = sd[ifv], sd[ifv + 1]
    if pc.linkage:
        psi = sd[pc.s6]
    else:
        psi = ps.psi_blk if ps.psi_ok else bicycle_angle(sd[a + 6], sd[a + 7], pc.c)
    wheel = sd[pc.idiff] * pc.drive_r
    zz = sd[a + 10]
    if ps.has_last:
        tau = ps.last_n * pc.dt
        ps.cmd_speed = ps.lu1 + tau * (ps.lp1 + 0.5 * ps.lmu1 * tau)
        arg = ps.lw + ps.lmu2 * tau
        ps.tanh_arg, ps.tanh_val = arg, math.tanh(arg)
        pcmd = ps.lm * ps.tanh_val
        pm = pc.pmax
        ps.cmd_psi = pm if pcmd > pm else (-pm if pcmd < -pm else pcmd)
        ps.has_last = 0
    psi_cmd = ps.cmd_psi
    out[0, k] = vx
    out[1, k] = vy + 0.5 * pc.dt * sd[ig + 2] * vx  # in the mid-step frame (MujocoPlant)
    out[2, k] = fvy * math.cos(psi) - fvx * math.sin(psi)
    out[3, k] = sd[ig + 2]
    out[4, k] = psi
    out[5, k] = psi_cmd
    out[6, k] = psi - psi_cmd
    out[7, k] = ps.cmd_speed
    out[8, k] = wheel
    out[9, k] = wheel - vx
    out[10, k] = sd[pc.idrive]
    out[11, k] = math.acos(zz if -1.0 <= zz <= 1.0 else math.copysign(1.0, zz))
    if pc.nloads == 4:
        m = sd[pc.loads[0]]
        for i in range(1, 4):
            v = sd[pc.loads[i]]
            if v < m:
                m = v
        out[12, k] = m


__all__ = ["DIAG_NAMES", "OK", "PLANT_STATE", "STATUS_TEXT", "PlantConstants", "Record",
           "bicycle_angle", "check_contacts", "diagnostics", "drive_target", "finish",
           "linkage_targets", "make_record", "measure", "same_bits", "servo_period",
           "servo_period_contact",
           "servo_profile", "servo_targets", "tanh_reusing", "true_state",
           "TyreStepConstants", "body_velocity", "forces_c", "tyre_step",
           "tyre_step_constants", "wheel_step"]
