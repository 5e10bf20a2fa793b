"""Compiled per-step and per-period functions of the MuJoCo plant (both steering variants).

Transcriptions of :class:`carsim.physics.MujocoPlant`'s ``_run``, ``_check_contacts``,
``_finish``, ``_measure``, ``true_state`` and ``diagnostics``, operation for operation, over
arrays: the plant's constants (``pf`` floats, ``pi`` ints), its mutable state (``ps``, ``pn``)
and the raw MuJoCo views of :mod:`carsim.fast.mjbind`. Each function returns a status code
instead of raising; :mod:`carsim.fast.loop` hands any failure to the Python loop.

The ``"linkage"`` variant (:class:`carsim.physics.linkage.LinkagePlant`: the steering hooks
``_read_block``, ``_psi_of``, ``_sensor_psi``, ``_true_psi``) is the flag ``pi[PI_LINKAGE]``:
the functions branch on it (once per step in the per-step loop, once per period elsewhere).
The per-step targets and the inverse Ackermann map are the Python plant's own functions
(:mod:`carsim.physics.steps`, :func:`carsim.ackermann.bicycle_angle`), compiled. The
linkage variant's steering measurement is the column sensor ``sd[pi[PI_S6]]``, which stands
for entry 6 of every measurement block (for the servo variant ``pi[PI_S6]`` is that entry
itself, the left knuckle sensor), and its true steering angle ``qpos[pi[PI_QSTEER]]``.
"""

from __future__ import annotations

import math

import numpy as np

from carsim import ackermann
from carsim.fast.guard import STEP_OK, guarded_step21
from carsim.fast.jit import jit as _jit
from carsim.fast.jit import jit_inline as _jit_inline
from carsim.physics import steps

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

# Plant constants: float array PF and int array PI (indices).
(PF_DT, PF_INV_R, PF_C, PF_FF, PF_TFF, PF_LEAD, PF_PMAX, PF_COS_TILT, PF_DRIVE_R, PF_SX, PF_SY,
 PF_ST, PF_SP, PF_NOISY) = range(14)
# PI_IL, PI_IR: the knuckle servos (both the column servo in the linkage variant); PI_LINKAGE:
# 1 for the linkage variant, else 0; PI_S6: sensordata index of measurement block entry 6;
# PI_QSTEER: qpos index of the steering column (linkage variant; 0 otherwise).
(PI_IA, PI_IL, PI_IR, PI_NW, PI_QR, PI_QK0, PI_QK1, PI_BLK, PI_IV, PI_IFV, PI_IG, PI_IDIFF,
 PI_IDRIVE, PI_AIR_STEPS, PI_NLOADS, PI_LOAD0, PI_LOAD1, PI_LOAD2, PI_LOAD3, PI_LAT,
 PI_LINKAGE, PI_S6, PI_QSTEER) = range(23)
PI_SIZE = PI_QSTEER + 1
# Plant state: float array PS, int array PN.
# PS_TANH_ARG / PS_TANH_VAL: the last tanh the diagnostics evaluated (argument, value), which
# the law needs again at the same instant when the compensator's w is that argument. Any
# pair written together is valid at any later instant (the zeros of a fresh array too).
(PS_HEADING, PS_CMD_SPEED, PS_CMD_PSI, PS_LU1, PS_LP1, PS_LMU1, PS_LW, PS_LMU2,
 PS_LM, PS_MEAS_THETA, PS_PSI_BLK, PS_TANH_ARG, PS_TANH_VAL) = range(13)
PS_SIZE = PS_TANH_VAL + 1
PN_NSTEP, PN_AIRBORNE, PN_HAS_LAST, PN_LAST_N, PN_AIR0 = range(5)
PN_NOISE_I = PN_AIR0 + 4
PN_PSI_OK = PN_NOISE_I + 1  # PS_PSI_BLK holds the steering angle of the sensors now
PN_SIZE = PN_PSI_OK + 1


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
                 cst: int, cgeom: int, tyres: np.ndarray, chassis: np.ndarray, pf: np.ndarray,
                 pi: np.ndarray, pn: np.ndarray, sd: np.ndarray, ring: np.ndarray, u1: float,
                 p1: float, mu1: float, w: float, mu2: float, M: float, n: int) -> int:
    """:meth:`MujocoPlant._run` for one command over ``n`` physics steps; a status.

    The linkage variant's when ``pi[PI_LINKAGE]`` is set. With latency, the
    measurement block of every step goes into the ring buffer ``ring`` (entry 6 the
    steering column's sensor in the linkage variant).
    """
    dt, inv_r, c, ff = pf[PF_DT], pf[PF_INV_R], pf[PF_C], pf[PF_FF]
    pmax = pf[PF_PMAX]
    ia, il, ir, nw = pi[PI_IA], pi[PI_IL], pi[PI_IR], pi[PI_NW]
    d0, d1, d2 = drive_target(u1, p1, mu1, pf[PF_LEAD], pf[PF_TFF])
    air = pn[PN_AIRBORNE] != 0
    lat, blk, nring = pi[PI_LAT], pi[PI_BLK], ring.shape[0]
    lk, s6 = pi[PI_LINKAGE] != 0, pi[PI_S6]
    pn[PN_PSI_OK] = 0
    for k in range(n):
        tau = (k + 0.5) * dt
        if lk:
            ctrl[ia], ctrl[il] = linkage_targets(tau, d0, d1, d2, inv_r, M, w, mu2, ff, pmax)
        else:
            ctrl[ia], ctrl[il], ctrl[ir] = servo_targets(tau, d0, d1, d2, inv_r, M, w, mu2,
                                                         ff, pmax, c)
        if guarded_step21(mp, dp) != STEP_OK:
            return ERR_MUJOCO
        nc = ncon[0]
        if nc != nw or air:
            st, air = check_contacts(nc, contacts, cst, cgeom, tyres, chassis,
                                     pn[PN_AIR0:PN_AIR0 + 4],
                                     pi[PI_AIR_STEPS])
            if st != OK:
                pn[PN_AIRBORNE] = 1 if air else 0
                return st
        if lat:
            row = (pn[PN_NSTEP] + k + 1) % nring
            for i in range(11):
                ring[row, i] = sd[blk + i]
            if lk:
                ring[row, 6] = sd[s6]
    pn[PN_AIRBORNE] = 1 if air else 0
    return OK


@_jit
def servo_profile(pf: np.ndarray, pi: np.ndarray, cmds: np.ndarray, M: float, n: int,
                  out: np.ndarray) -> None:
    """The actuator controls the per-step loop applies for logged commands, without stepping.

    ``cmds`` (P, 5) rows ``(u1, p1, w, mu1, mu2)`` as in :func:`closed_loop`'s log, ``M``
    the controller's steering limit [rad]; ``out`` (P * n, 3) gets ``(drive, left, right)``
    of every physics step (for a ``rollout`` replay): the targets of actuators
    ``pi[PI_IA]``, ``pi[PI_IL]``, ``pi[PI_IR]`` (in the linkage variant ``left`` and
    ``right`` are both the column target).
    """
    dt, inv_r, c, ff, pmax = pf[PF_DT], pf[PF_INV_R], pf[PF_C], pf[PF_FF], pf[PF_PMAX]
    lk = pi[PI_LINKAGE] != 0
    for j in range(cmds.shape[0]):
        u1, p1, w, mu1, mu2 = cmds[j, 0], cmds[j, 1], cmds[j, 2], cmds[j, 3], cmds[j, 4]
        d0, d1, d2 = drive_target(u1, p1, mu1, pf[PF_LEAD], pf[PF_TFF])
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
def measure(x: float, y: float, ax: float, ay: float, psi: float, pf: np.ndarray,
            ps: np.ndarray, pn: np.ndarray,
            normals: np.ndarray) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant._measure` of a sensor block: ``(x, y, theta, psi)``.

    The block's entries 0, 1 (``x``, ``y`` [m]) and 3, 4 (``ax``, ``ay``: the heading axis),
    passed as floats (a view of the block would cost reference counting every period), and
    ``psi`` [rad], its steering angle (``MujocoPlant._psi_of``), computed by the caller. The
    noise is the next row of ``normals``, drawn beforehand from the plant's generator
    (``standard_normal((N, 4))`` gives the same stream as N draws of 4).
    """
    mt = ps[PS_MEAS_THETA]
    mt += (math.atan2(ay, ax) - mt + math.pi) % (2.0 * math.pi) - math.pi
    ps[PS_MEAS_THETA] = mt
    theta = mt
    if pf[PF_NOISY] != 0.0:
        j = pn[PN_NOISE_I]
        pn[PN_NOISE_I] = j + 1
        x += pf[PF_SX] * normals[j, 0]
        y += pf[PF_SY] * normals[j, 1]
        theta += pf[PF_ST] * normals[j, 2]
        psi += pf[PF_SP] * normals[j, 3]
    return x, y, theta, psi


@_jit_inline
def finish(sd: np.ndarray, warnings: np.ndarray, pf: np.ndarray, pi: np.ndarray,
           ps: np.ndarray, pn: np.ndarray, ring: np.ndarray, normals: np.ndarray, u1: float,
           p1: float, mu1: float, w: float, mu2: float, M: float,
           n: int) -> tuple[int, float, float, float, float]:
    """:meth:`MujocoPlant._finish`: checks and the measurement ``(status, x, y, theta, psi)``."""
    pn[PN_NSTEP] += n
    pn[PN_HAS_LAST] = 1
    pn[PN_LAST_N] = n
    ps[PS_LU1], ps[PS_LP1], ps[PS_LMU1] = u1, p1, mu1
    ps[PS_LW], ps[PS_LMU2], ps[PS_LM] = w, mu2, M
    for i in range(warnings.shape[0]):
        if warnings[i] != 0:
            return ERR_WARNING, 0.0, 0.0, 0.0, 0.0
    a, s6 = pi[PI_BLK], pi[PI_S6]
    lk = pi[PI_LINKAGE] != 0
    # The block as the plant reads it: entry 6 is sd[s6] (sd[a + 6] in the servo variant).
    tot = 0.0
    for i in range(11):
        tot += sd[s6 if i == 6 else a + i]
    if not math.isfinite(tot) or sd[a + 10] < pf[PF_COS_TILT]:
        for i in range(11):
            if not math.isfinite(sd[s6 if i == 6 else a + i]):
                return ERR_POSE, 0.0, 0.0, 0.0, 0.0
        if sd[a + 10] < pf[PF_COS_TILT]:
            return ERR_POSE, 0.0, 0.0, 0.0, 0.0
    h = ps[PS_HEADING]
    h = h + ((math.atan2(sd[a + 4], sd[a + 3]) - h + math.pi) % _TWO_PI - math.pi)
    ps[PS_HEADING] = h
    lat = pi[PI_LAT]
    if lat:
        s = pn[PN_NSTEP] - lat
        r = 0 if s <= 0 else s % (lat + 1)  # entry 6 of a row: already the column (linkage)
        psi = ring[r, 6] if lk else bicycle_angle(ring[r, 6], ring[r, 7], pf[PF_C])
        x, y, th, psi = measure(ring[r, 0], ring[r, 1], ring[r, 3], ring[r, 4], psi, pf, ps,
                                pn, normals)
        return OK, x, y, th, psi
    psi = sd[s6] if lk else bicycle_angle(sd[a + 6], sd[a + 7], pf[PF_C])
    if pf[PF_NOISY] != 0.0:
        x, y, th, psi = measure(sd[a], sd[a + 1], sd[a + 3], sd[a + 4], psi, pf, ps, pn,
                                normals)
        return OK, x, y, th, psi
    ps[PS_MEAS_THETA] = h
    ps[PS_PSI_BLK] = psi
    pn[PN_PSI_OK] = 1
    return OK, sd[a], sd[a + 1], h, psi


@_jit_inline
def true_state(qpos: np.ndarray, sd: np.ndarray, pf: np.ndarray, pi: np.ndarray,
               ps: np.ndarray, pn: np.ndarray) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant.true_state`.

    Servo variant: the steering angle is that of the knuckle sensors, computed by
    :func:`finish`, when the sensors read the very knuckle angles of ``qpos`` (no noise, no
    latency): same inputs, same result, one evaluation. Linkage variant: the column's
    ``qpos``.
    """
    qr = pi[PI_QR]
    x, y = qpos[qr], qpos[qr + 1]
    qw, qx, qy, qz = qpos[qr + 3], qpos[qr + 4], qpos[qr + 5], qpos[qr + 6]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    h = ps[PS_HEADING]
    theta = h + ((yaw - h + math.pi) % _TWO_PI - math.pi)
    if pi[PI_LINKAGE]:
        return x, y, theta, qpos[pi[PI_QSTEER]]
    dl, dr, a = qpos[pi[PI_QK0]], qpos[pi[PI_QK1]], pi[PI_BLK]
    if pn[PN_PSI_OK] and same_bits(dl, sd[a + 6]) and same_bits(dr, sd[a + 7]):
        return x, y, theta, ps[PS_PSI_BLK]
    return x, y, theta, bicycle_angle(dl, dr, pf[PF_C])


@_jit_inline
def diagnostics(sd: np.ndarray, pf: np.ndarray, pi: np.ndarray, ps: np.ndarray,
                pn: np.ndarray, out: np.ndarray, k: int) -> None:
    """:meth:`MujocoPlant.diagnostics` into column ``k`` of ``out`` (rows :data:`DIAG_NAMES`)."""
    iv, ifv, ig, a = pi[PI_IV], pi[PI_IFV], pi[PI_IG], pi[PI_BLK]
    vx, vy = sd[iv], sd[iv + 1]
    fvx, fvy = sd[ifv], sd[ifv + 1]
    if pi[PI_LINKAGE]:
        psi = sd[pi[PI_S6]]
    else:
        psi = ps[PS_PSI_BLK] if pn[PN_PSI_OK] else bicycle_angle(sd[a + 6], sd[a + 7], pf[PF_C])
    wheel = sd[pi[PI_IDIFF]] * pf[PF_DRIVE_R]
    zz = sd[a + 10]
    if pn[PN_HAS_LAST]:
        tau = pn[PN_LAST_N] * pf[PF_DT]
        ps[PS_CMD_SPEED] = ps[PS_LU1] + tau * (ps[PS_LP1] + 0.5 * ps[PS_LMU1] * tau)
        arg = ps[PS_LW] + ps[PS_LMU2] * tau
        ps[PS_TANH_ARG], ps[PS_TANH_VAL] = arg, math.tanh(arg)
        pc = ps[PS_LM] * ps[PS_TANH_VAL]
        pm = pf[PF_PMAX]
        ps[PS_CMD_PSI] = pm if pc > pm else (-pm if pc < -pm else pc)
        pn[PN_HAS_LAST] = 0
    psi_cmd = ps[PS_CMD_PSI]
    out[0, k] = vx
    out[1, k] = vy
    out[2, k] = fvy * math.cos(psi) - fvx * math.sin(psi)
    out[3, k] = sd[ig + 2]
    out[4, k] = psi
    out[5, k] = psi_cmd
    out[6, k] = psi - psi_cmd
    out[7, k] = ps[PS_CMD_SPEED]
    out[8, k] = wheel
    out[9, k] = wheel - vx
    out[10, k] = sd[pi[PI_IDRIVE]]
    out[11, k] = math.acos(zz if -1.0 <= zz <= 1.0 else math.copysign(1.0, zz))
    if pi[PI_NLOADS] == 4:
        m = sd[pi[PI_LOAD0]]
        for i in range(1, 4):
            v = sd[pi[PI_LOAD0 + i]]
            if v < m:
                m = v
        out[12, k] = m


__all__ = ["DIAG_NAMES", "OK", "STATUS_TEXT", "bicycle_angle", "check_contacts", "diagnostics",
           "drive_target",
           "finish", "linkage_targets", "measure", "same_bits", "servo_period", "servo_profile",
           "servo_targets", "tanh_reusing", "true_state"]
