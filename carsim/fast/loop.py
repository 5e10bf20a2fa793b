"""The compiled per-period loop of the sampled-data closed loop on the MuJoCo plant.

:func:`closed_loop` (numba, ``nogil``) runs a whole run: at every control instant it logs the
true state, the measurement, ``qpos`` and the plant diagnostics, evaluates the controller
(law (27), compensator, singularity policy) and, except at the last instant, applies the
command profile at every physics step (drive target, ``tanh`` steering profile, Ackermann
knuckle angles with velocity feed-forward) and steps MuJoCo through ``mj_step2`` /
``mj_step1`` called from compiled code (:mod:`carsim.fast.mjbind`). It is a transcription of
:func:`carsim.simulate.run_sampled` driving :class:`carsim.physics.MujocoPlant` and
:class:`carsim.controller.DFLController`, operation for operation, so that the logs are the
Python loop's bit for bit (tests/test_fast_loop.py).

:func:`run_sampled_fast` is the Python driver with :func:`run_sampled`'s signature. It runs
what the compiled loop supports (servo steering, the built-in reference kinds; noise and
latency included) and falls back to the Python loop, with a one-line note, for anything
else. Any failure inside the compiled loop (singular controller, MuJoCo warning, airborne
wheel, tilt, non-finite value) makes it re-run the Python loop, which raises the
error with its usual message: error paths are never re-implemented.

The module is longer than most (about 500 lines) because the loop and the Python glue that
packs the plant, controller and reference into arrays belong together.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numba
import numpy as np

from carsim.controller import DFLController
from carsim.events import PolicyEvent
from carsim.fast import kernels
from carsim.fast.mjbind import Binding, bind, mj_step1, mj_step2
from carsim.kinematics import CarState, w_from_steering
from carsim.plant import Plant
from carsim.references import (
    CircleReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    ShuttleReference,
    WaypointReference,
)
from carsim.timing import control_steps, time_grid
from carsim.trajectory import Trajectory

_NJIT = {"cache": True, "nogil": True}
_TWO_PI = 2.0 * math.pi

#: Status codes of the compiled functions (anything but OK sends the run to Python).
OK, ERR_CONTACT, ERR_WARNING, ERR_POSE, ERR_CONTROLLER, ERR_STATE, ERR_REFERENCE = range(7)
STATUS_TEXT = ("ok", "contact check failed", "MuJoCo warning", "non-finite or tilted pose",
               "controller singular", "non-finite true state", "reference out of range")

#: Diagnostics in the order the compiled loop writes them (MujocoPlant.diagnostics keys).
DIAG_NAMES = ("speed", "lateral_slip", "front_slip", "yaw_rate", "psi", "psi_cmd",
              "steer_error", "speed_cmd", "wheel_speed", "drive_slip", "drive_torque", "tilt",
              "min_wheel_load")

#: Event kinds written by the compiled controller.
EV_COAST_START, EV_COAST_END, EV_PARKED_SLOW, EV_PARKED_LIMIT = range(4)

# Plant constants: float array PF and int array PI (indices).
(PF_DT, PF_INV_R, PF_C, PF_FF, PF_TFF, PF_LEAD, PF_PMAX, PF_COS_TILT, PF_DRIVE_R, PF_SX, PF_SY,
 PF_ST, PF_SP, PF_NOISY) = range(14)
(PI_IA, PI_IL, PI_IR, PI_NW, PI_QR, PI_QK0, PI_QK1, PI_BLK, PI_IV, PI_IFV, PI_IG, PI_IDIFF,
 PI_IDRIVE, PI_AIR_STEPS, PI_NLOADS, PI_LOAD0, PI_LOAD1, PI_LOAD2, PI_LOAD3, PI_LAT) = range(20)
# Plant state: float array PS, int array PN.
(PS_HEADING, PS_CMD_SPEED, PS_CMD_PSI, PS_LU1, PS_LP1, PS_LMU1, PS_LW, PS_LMU2,
 PS_LM, PS_MEAS_THETA, PS_PSI_BLK) = range(11)
PN_NSTEP, PN_AIRBORNE, PN_HAS_LAST, PN_LAST_N, PN_AIR0 = range(5)
PN_NOISE_I = PN_AIR0 + 4
PN_PSI_OK = PN_NOISE_I + 1  # PS_PSI_BLK holds the steering angle of the sensors now
# Controller constants CF (floats) and controller state CS (floats).
(CF_L, CF_M, CF_MIN_SPEED, CF_GOAL_TOL, CF_MARGIN, CF_GX, CF_GY, CF_HAS_GOAL, CF_RAISE,
 CF_MEASURED_W) = range(10)
CS_U1, CS_P1, CS_W, CS_STOPPED, CS_COASTING = range(5)


# --------------------------------------------------------------------------- plant


@numba.njit(**_NJIT)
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


@numba.njit(**_NJIT)
def drive_target(u1: float, p1: float, mu1: float, lead: float,
                 tff: float) -> tuple[float, float, float]:
    """:meth:`MujocoPlant._drive_target`: ``(c0, c1, c2)`` of ``c0 + tau (c1 + c2 tau)``."""
    hj = 0.5 * mu1
    return (u1 - lead * (p1 - hj * lead) + tff * (p1 - 2.0 * hj * lead),
            p1 - 2.0 * hj * lead + tff * 2.0 * hj, hj)


@numba.njit(**_NJIT)
def servo_targets(tau: float, d0: float, d1: float, d2: float, inv_r: float, M: float,
                  w: float, mu2: float, ff: float, pmax: float,
                  c: float) -> tuple[float, float, float]:
    """Drive, left and right knuckle targets at ``tau`` [s] into the period (one step)."""
    Mmu2 = M * mu2
    Minv_mu2 = mu2 / M if M != 0.0 else 0.0
    drive = (d0 + tau * (d1 + d2 * tau)) * inv_r
    psi = M * math.tanh(w + mu2 * tau)
    rate = (Mmu2 - psi * psi * Minv_mu2) * ff  # (kv/kp) dpsi/dt
    if pmax < M and (psi > pmax or psi < -pmax):
        psi = pmax if psi > 0.0 else -pmax
        rate = 0.0
    t = math.tan(psi)
    a = 1.0 - c * t
    b = 1.0 + c * t
    s = (1.0 + t * t) * rate
    return drive, math.atan(t / a) + s / (a * a + t * t), math.atan(t / b) + s / (b * b + t * t)


@numba.njit(**_NJIT)
def servo_period(mp: int, dp: int, ctrl: np.ndarray, ncon: np.ndarray, contacts: np.ndarray,
                 cst: int, cgeom: int, tyres: np.ndarray, chassis: np.ndarray, pf: np.ndarray,
                 pi: np.ndarray, pn: np.ndarray, sd: np.ndarray, ring: np.ndarray, u1: float,
                 p1: float, mu1: float, w: float, mu2: float, M: float, n: int) -> int:
    """:meth:`MujocoPlant._run_servo` for one command over ``n`` physics steps; a status.

    With latency, the measurement block of every step goes into the ring buffer ``ring``.
    """
    dt, inv_r, c, ff = pf[PF_DT], pf[PF_INV_R], pf[PF_C], pf[PF_FF]
    pmax = pf[PF_PMAX]
    ia, il, ir, nw = pi[PI_IA], pi[PI_IL], pi[PI_IR], pi[PI_NW]
    d0, d1, d2 = drive_target(u1, p1, mu1, pf[PF_LEAD], pf[PF_TFF])
    air = pn[PN_AIRBORNE] != 0
    airc = pn[PN_AIR0:PN_AIR0 + 4]
    lat, blk, nring = pi[PI_LAT], pi[PI_BLK], ring.shape[0]
    pn[PN_PSI_OK] = 0
    for k in range(n):
        tau = (k + 0.5) * dt
        ctrl[ia], ctrl[il], ctrl[ir] = servo_targets(tau, d0, d1, d2, inv_r, M, w, mu2, ff,
                                                     pmax, c)
        mj_step2(mp, dp)
        mj_step1(mp, dp)
        nc = ncon[0]
        if nc != nw or air:
            st, air = check_contacts(nc, contacts, cst, cgeom, tyres, chassis, airc,
                                     pi[PI_AIR_STEPS])
            if st != OK:
                pn[PN_AIRBORNE] = 1 if air else 0
                return st
        if lat:
            row = (pn[PN_NSTEP] + k + 1) % nring
            for i in range(11):
                ring[row, i] = sd[blk + i]
    pn[PN_AIRBORNE] = 1 if air else 0
    return OK


@numba.njit(**_NJIT)
def servo_profile(pf: np.ndarray, cmds: np.ndarray, M: float, n: int,
                  out: np.ndarray) -> None:
    """The actuator controls the servo loop applies for logged commands, without stepping.

    ``cmds`` (P, 5) rows ``(u1, p1, w, mu1, mu2)`` as in :func:`closed_loop`'s log, ``M``
    the controller's steering limit [rad]; ``out``
    (P * n, 3) gets ``(drive, left, right)`` of every physics step (for a ``rollout`` replay).
    """
    dt, inv_r, c, ff, pmax = pf[PF_DT], pf[PF_INV_R], pf[PF_C], pf[PF_FF], pf[PF_PMAX]
    for j in range(cmds.shape[0]):
        u1, p1, w, mu1, mu2 = cmds[j, 0], cmds[j, 1], cmds[j, 2], cmds[j, 3], cmds[j, 4]
        d0, d1, d2 = drive_target(u1, p1, mu1, pf[PF_LEAD], pf[PF_TFF])
        for k in range(n):
            tau = (k + 0.5) * dt
            r = j * n + k
            out[r, 0], out[r, 1], out[r, 2] = servo_targets(tau, d0, d1, d2, inv_r, M, w, mu2,
                                                            ff, pmax, c)


@numba.njit(**_NJIT)
def _psi_of(c: float, dl: float, dr: float) -> float:
    tl, tr = math.tan(dl), math.tan(dr)
    return 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))


@numba.njit(**_NJIT)
def measure(blk: np.ndarray, pf: np.ndarray, ps: np.ndarray, pn: np.ndarray,
            normals: np.ndarray) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant._measure` of a sensor block: ``(x, y, theta, psi)``.

    The noise is the next row of ``normals``, drawn beforehand from the plant's generator
    (``standard_normal((N, 4))`` gives the same stream as N draws of 4).
    """
    x, y = blk[0], blk[1]
    mt = ps[PS_MEAS_THETA]
    mt += (math.atan2(blk[4], blk[3]) - mt + math.pi) % (2.0 * math.pi) - math.pi
    ps[PS_MEAS_THETA] = mt
    theta = mt
    psi = _psi_of(pf[PF_C], blk[6], blk[7])
    if pf[PF_NOISY] != 0.0:
        j = pn[PN_NOISE_I]
        pn[PN_NOISE_I] = j + 1
        x += pf[PF_SX] * normals[j, 0]
        y += pf[PF_SY] * normals[j, 1]
        theta += pf[PF_ST] * normals[j, 2]
        psi += pf[PF_SP] * normals[j, 3]
    return x, y, theta, psi


@numba.njit(**_NJIT)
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
    a = pi[PI_BLK]
    tot = 0.0
    for i in range(11):
        tot += sd[a + i]
    if not math.isfinite(tot) or sd[a + 10] < pf[PF_COS_TILT]:
        for i in range(11):
            if not math.isfinite(sd[a + i]):
                return ERR_POSE, 0.0, 0.0, 0.0, 0.0
        if sd[a + 10] < pf[PF_COS_TILT]:
            return ERR_POSE, 0.0, 0.0, 0.0, 0.0
    h = ps[PS_HEADING]
    h = h + ((math.atan2(sd[a + 4], sd[a + 3]) - h + math.pi) % _TWO_PI - math.pi)
    ps[PS_HEADING] = h
    lat = pi[PI_LAT]
    if lat:
        s = pn[PN_NSTEP] - lat
        x, y, th, psi = measure(ring[0 if s <= 0 else s % (lat + 1)], pf, ps, pn, normals)
        return OK, x, y, th, psi
    if pf[PF_NOISY] != 0.0:
        x, y, th, psi = measure(sd[a:a + 11], pf, ps, pn, normals)
        return OK, x, y, th, psi
    ps[PS_MEAS_THETA] = h
    psi = _psi_of(pf[PF_C], sd[a + 6], sd[a + 7])
    ps[PS_PSI_BLK] = psi
    pn[PN_PSI_OK] = 1
    return OK, sd[a], sd[a + 1], h, psi


@numba.njit(**_NJIT)
def true_state(qpos: np.ndarray, pf: np.ndarray, pi: np.ndarray,
               ps: np.ndarray) -> tuple[float, float, float, float]:
    """:meth:`MujocoPlant.true_state` (servo variant)."""
    qr = pi[PI_QR]
    x, y = qpos[qr], qpos[qr + 1]
    qw, qx, qy, qz = qpos[qr + 3], qpos[qr + 4], qpos[qr + 5], qpos[qr + 6]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    h = ps[PS_HEADING]
    theta = h + ((yaw - h + math.pi) % _TWO_PI - math.pi)
    return x, y, theta, _psi_of(pf[PF_C], qpos[pi[PI_QK0]], qpos[pi[PI_QK1]])


@numba.njit(**_NJIT)
def diagnostics(sd: np.ndarray, pf: np.ndarray, pi: np.ndarray, ps: np.ndarray,
                pn: np.ndarray, out: np.ndarray) -> None:
    """:meth:`MujocoPlant.diagnostics` into ``out`` (order :data:`DIAG_NAMES`)."""
    iv, ifv, ig, a = pi[PI_IV], pi[PI_IFV], pi[PI_IG], pi[PI_BLK]
    vx, vy = sd[iv], sd[iv + 1]
    fvx, fvy = sd[ifv], sd[ifv + 1]
    psi = ps[PS_PSI_BLK] if pn[PN_PSI_OK] else _psi_of(pf[PF_C], sd[a + 6], sd[a + 7])
    wheel = sd[pi[PI_IDIFF]] * pf[PF_DRIVE_R]
    zz = sd[a + 10]
    if pn[PN_HAS_LAST]:
        tau = pn[PN_LAST_N] * pf[PF_DT]
        ps[PS_CMD_SPEED] = ps[PS_LU1] + tau * (ps[PS_LP1] + 0.5 * ps[PS_LMU1] * tau)
        pc = ps[PS_LM] * math.tanh(ps[PS_LW] + ps[PS_LMU2] * tau)
        pm = pf[PF_PMAX]
        ps[PS_CMD_PSI] = pm if pc > pm else (-pm if pc < -pm else pc)
        pn[PN_HAS_LAST] = 0
    psi_cmd = ps[PS_CMD_PSI]
    out[0] = vx
    out[1] = vy
    out[2] = fvy * math.cos(psi) - fvx * math.sin(psi)
    out[3] = sd[ig + 2]
    out[4] = psi
    out[5] = psi_cmd
    out[6] = psi - psi_cmd
    out[7] = ps[PS_CMD_SPEED]
    out[8] = wheel
    out[9] = wheel - vx
    out[10] = sd[pi[PI_IDRIVE]]
    out[11] = math.acos(zz if -1.0 <= zz <= 1.0 else math.copysign(1.0, zz))
    if pi[PI_NLOADS] == 4:
        m = sd[pi[PI_LOAD0]]
        for i in range(1, 4):
            v = sd[pi[PI_LOAD0 + i]]
            if v < m:
                m = v
        out[12] = m


# --------------------------------------------------------------------------- controller


@numba.njit(**_NJIT)
def _park(cf: np.ndarray, cs: np.ndarray, x: float, y: float) -> tuple[bool, float]:
    if cf[CF_HAS_GOAL] == 0.0:
        return False, 0.0
    dist = kernels.hypot(x - cf[CF_GX], y - cf[CF_GY])
    if dist > cf[CF_GOAL_TOL]:
        return False, dist
    cs[CS_STOPPED] = 1.0
    return True, dist


@numba.njit(**_NJIT)
def law(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray, gains: np.ndarray,
        cf: np.ndarray, cs: np.ndarray, t: float, x: float, y: float, theta: float, w: float,
        u1: float, p1: float, ev: np.ndarray,
        nev: int) -> tuple[int, float, float, int]:
    """:meth:`DFLController.law`: ``(status, mu1, mu2, number of events)``.

    An event is a row ``(t, kind, |u1|, distance to the goal)`` of ``ev``.
    """
    if cs[CS_STOPPED] != 0.0:
        return OK, 0.0, 0.0, nev
    tw = math.tanh(w)
    at_limit = abs(tw) >= 1.0 - cf[CF_MARGIN]
    slow = abs(u1) < cf[CF_MIN_SPEED]
    if at_limit:
        parked, dist = _park(cf, cs, x, y)
        if not parked:
            return ERR_CONTROLLER, 0.0, 0.0, nev
        ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_PARKED_LIMIT, abs(u1), dist
        return OK, 0.0, 0.0, nev + 1
    if slow:
        parked, dist = _park(cf, cs, x, y)
        if parked:
            ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_PARKED_SLOW, abs(u1), dist
            return OK, 0.0, 0.0, nev + 1
    c, s = math.cos(theta), math.sin(theta)
    L, M = cf[CF_L], cf[CF_M]
    b1, b2 = kernels.demanded_cs(kind, rp, breaks, coef, gains, t, x, y, c, s,
                                 kernels.eta1_t(tw, L, M), u1, p1)
    if math.isnan(b1) and kind == kernels.REF_WAYPOINTS:
        return ERR_REFERENCE, 0.0, 0.0, nev
    if slow:
        if cf[CF_RAISE] != 0.0:
            return ERR_CONTROLLER, 0.0, 0.0, nev
        if cs[CS_COASTING] == 0.0:
            cs[CS_COASTING] = 1.0
            ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_COAST_START, abs(u1), 0.0
            nev += 1
        mu1, mu2 = kernels.coast_inputs_cs(c, s, b1, b2)
        return OK, mu1, mu2, nev
    if cs[CS_COASTING] != 0.0:
        cs[CS_COASTING] = 0.0
        ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_COAST_END, abs(u1), 0.0
        nev += 1
    mu1, mu2 = kernels.tracking_inputs_cs(c, s, kernels.beta_t(w, tw, L, M), u1, b1, b2)
    if not (math.isfinite(mu1) and math.isfinite(mu2)):
        return ERR_CONTROLLER, 0.0, 0.0, nev
    return OK, mu1, mu2, nev


# --------------------------------------------------------------------------- the run


@numba.njit(**_NJIT)
def closed_loop(mp: int, dp: int, ctrl: np.ndarray, qpos: np.ndarray, sd: np.ndarray,
                warnings: np.ndarray, ncon: np.ndarray, contacts: np.ndarray, cst: int,
                cgeom: int, tyres: np.ndarray, chassis: np.ndarray, pf: np.ndarray,
                pi: np.ndarray, ps: np.ndarray, pn: np.ndarray, ring: np.ndarray,
                normals: np.ndarray, kind: int, rp: np.ndarray,
                breaks: np.ndarray, coef: np.ndarray, gains: np.ndarray, cf: np.ndarray,
                cs: np.ndarray, times: np.ndarray, period: float, nsteps: int,
                meas0: np.ndarray, state: np.ndarray, measured: np.ndarray,
                cmds: np.ndarray, diag: np.ndarray, qlog: np.ndarray,
                ev: np.ndarray) -> tuple[int, int, int]:
    """The whole run (:func:`carsim.simulate.run_sampled`): ``(status, instant, events)``.

    Logs into the preallocated ``state``, ``measured`` (N, 4), ``cmds`` (N, 5: u1, p1, w,
    mu1, mu2), ``diag`` (N, len(DIAG_NAMES)), ``qlog`` (N, nq), ``ev`` (N, 4).
    """
    n = times.shape[0]
    mx, my, mth, mpsi = meas0[0], meas0[1], meas0[2], meas0[3]
    M = cf[CF_M]
    nev = 0
    nq = qpos.shape[0]
    for k in range(n):
        x, y, th, psi = true_state(qpos, pf, pi, ps)
        if not math.isfinite(x + y + th + psi):
            return ERR_STATE, k, nev
        state[k, 0], state[k, 1], state[k, 2], state[k, 3] = x, y, th, psi
        measured[k, 0], measured[k, 1], measured[k, 2], measured[k, 3] = mx, my, mth, mpsi
        for i in range(nq):
            qlog[k, i] = qpos[i]
        diagnostics(sd, pf, pi, ps, pn, diag[k])
        # DFLController.update
        tk = times[k]
        if cf[CF_MEASURED_W] != 0.0:
            limit = M * (1.0 - cf[CF_MARGIN])
            pm = max(-limit, min(limit, mpsi))
            if not -M < pm < M:
                return ERR_CONTROLLER, k, nev
            cs[CS_W] = math.atanh(pm / M)
        st, mu1, mu2, nev = law(kind, rp, breaks, coef, gains, cf, cs, tk, mx, my, mth,
                                cs[CS_W], cs[CS_U1], cs[CS_P1], ev, nev)
        if st != OK:
            return st, k, nev
        if cs[CS_STOPPED] != 0.0:
            cs[CS_U1] = 0.0
            cs[CS_P1] = 0.0
        cu1, cp1, cw = cs[CS_U1], cs[CS_P1], cs[CS_W]
        cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], cmds[k, 4] = cu1, cp1, cw, mu1, mu2
        T = period
        cs[CS_U1] = cu1 + T * (cp1 + 0.5 * mu1 * T)
        cs[CS_P1] = cp1 + mu1 * T
        cs[CS_W] = cw + mu2 * T
        if k + 1 < n:
            st = servo_period(mp, dp, ctrl, ncon, contacts, cst, cgeom, tyres, chassis, pf,
                              pi, pn, sd, ring, cu1, cp1, mu1, cw, mu2, M, nsteps)
            if st != OK:
                return st, k, nev
            st, mx, my, mth, mpsi = finish(sd, warnings, pf, pi, ps, pn, ring, normals, cu1,
                                           cp1, mu1, cw, mu2, M, nsteps)
            if st != OK:
                return st, k, nev
    return OK, n, nev


# --------------------------------------------------------------------------- Python glue


def reference_arrays(reference: object) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(kind, params, breaks, coef)`` of a built-in reference for :func:`kernels.ref_sample`.

    ``None`` for any other reference (exact types only: a subclass may override ``sample``).
    """
    empty1, empty2 = np.zeros(1), np.zeros((1, 36))
    r = reference
    if type(r) is ParkingReference:
        return kernels.REF_PARKING, np.array([r.x0, r.y0, r.x_goal, r.y_goal, r.r1, r.r2]), \
            empty1, empty2
    if type(r) is CircleReference:
        return kernels.REF_CIRCLE, np.array([r.R, r.omega, r.cx, r.cy, r.phase]), empty1, empty2
    if type(r) is FigureEightReference:
        return kernels.REF_FIGURE_EIGHT, np.array([r.a, r.omega, r.cx, r.cy]), empty1, empty2
    if type(r) is LaneChangeReference:
        return kernels.REF_LANE_CHANGE, np.array([r.speed, r.offset, r.t_change, r.duration, r.x0,
                                            r.y0]), empty1, empty2
    if type(r) is WaypointReference:
        return (kernels.REF_WAYPOINTS, np.zeros(1), np.array(r._breaks, dtype=float),
                np.array(r._coef, dtype=float))
    if type(r) is ShuttleReference:
        return kernels.REF_SHUTTLE, np.array([r.amplitude, r.omega, r.x0, r.y0, r._ux, r._uy]), \
            empty1, empty2
    return None


def unsupported_reason(controller: object, plant: object) -> str | None:
    """Why the compiled loop cannot run this pair (``None`` if it can)."""
    from carsim.physics import MujocoPlant

    if type(plant) is not MujocoPlant:
        return f"plant {type(plant).__name__} is not the MuJoCo plant"
    if type(controller) is not DFLController:
        return f"controller {type(controller).__name__} is not DFLController"
    if plant._linkage:
        return "the linkage steering variant is not compiled"
    if reference_arrays(controller.reference) is None:
        return f"reference {type(controller.reference).__name__} is not a built-in kind"
    if len(plant._tyres) != 4:
        return "the car does not have 4 tyres"
    names = tuple(plant.diagnostics())
    if names != DIAG_NAMES[:len(names)] or len(names) < 12:
        return f"plant diagnostics {names} differ from the compiled set"
    return None


@dataclass
class _PlantArrays:
    binding: Binding
    tyres: np.ndarray
    chassis: np.ndarray
    pf: np.ndarray
    pi: np.ndarray


def _plant_arrays(plant: object) -> _PlantArrays:
    """Constants of a :class:`MujocoPlant` for the compiled functions (cached on it)."""
    cached = getattr(plant, "_fast_arrays", None)
    if cached is not None:
        return cached
    p = plant
    m = p.model
    chassis = np.zeros(m.ngeom, dtype=np.bool_)
    chassis[list(p._chassis_geoms)] = True
    loads = list(p._s_loads) + [0] * (4 - len(p._s_loads))
    pf = np.array([p.timestep, p._inv_r, p._c, p._ff, p._tff, p._lead, p.params.M,
                   p._cos_tilt, p.drive_radius, *p._noise, 1.0 if p._noisy else 0.0])
    pi = np.array([p._drive, p._steer_acts[0], p._steer_acts[-1], len(p._tyres), p._qroot,
                   p._qk[0], p._qk[1], p._blk[0], p._s_vel, p._s_fvel, p._s_gyro, p._s_diff,
                   p._s_drive, p._air_steps, len(p._s_loads), *loads, p._latency_steps],
                  dtype=np.int64)
    arrays = _PlantArrays(bind(m, p.data), np.array(p._tyres, dtype=np.int64), chassis, pf, pi)
    p._fast_arrays = arrays
    return arrays


def _plant_state(plant: object, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray]:
    """Mutable plant state right after :meth:`MujocoPlant.reset`: ``ps, pn, ring, normals``.

    ``normals`` are the ``n - 1`` noise draws of a run of ``n`` instants, taken from the
    plant's generator now (it ends where the Python loop would leave it).
    """
    p = plant
    ps = np.zeros(PS_PSI_BLK + 1)
    ps[PS_HEADING], ps[PS_CMD_SPEED], ps[PS_CMD_PSI] = p._heading, p._cmd_speed, p._cmd_psi
    ps[PS_MEAS_THETA] = p._meas_theta
    ring = p._ring.copy() if p._latency_steps else np.zeros((1, 11))
    normals = p._rng.standard_normal((n - 1, 4)) if p._noisy and n > 1 else np.zeros((1, 4))
    pn = np.zeros(PN_PSI_OK + 1, dtype=np.int64)
    pn[PN_NSTEP] = p._nstep
    pn[PN_AIRBORNE] = int(p._airborne)
    pn[PN_AIR0:PN_AIR0 + 4] = p._air
    return ps, pn, ring, normals


def _controller_arrays(c: DFLController) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pol = c.policy
    goal = c.reference.goal
    cf = np.array([c.params.L, c.params.M, pol.min_speed, pol.goal_tolerance,
                   pol.steering_margin, goal[0] if goal else 0.0, goal[1] if goal else 0.0,
                   1.0 if goal is not None else 0.0, 1.0 if pol.on_zero_speed == "raise" else 0.0,
                   1.0 if c.w_source == "measured" else 0.0])
    cs = np.array([c.state.u1, c.state.p1, c.state.w, 0.0, 0.0])
    gains = np.array([*c.gains.x, *c.gains.y])
    return cf, cs, gains


def _event(c: DFLController, row: np.ndarray) -> PolicyEvent:
    """The :class:`PolicyEvent` the Python controller writes for a compiled event row."""
    t, kind, u1abs, dist = float(row[0]), int(row[1]), float(row[2]), float(row[3])
    if kind == EV_COAST_START:
        return PolicyEvent(t, "coast_start", f"|u1| = {u1abs:.3g} m/s: steering frozen")
    if kind == EV_COAST_END:
        return PolicyEvent(t, "coast_end", f"|u1| = {u1abs:.3g} m/s")
    if kind == EV_PARKED_SLOW:
        why = f"|u1| = {u1abs:.3g} m/s < {c.policy.min_speed:g}"
    else:
        why = f"steering at its limit (|psi| -> M) at |u1| = {u1abs:.3g} m/s"
    return PolicyEvent(t, "parked", f"{why}, {dist:.3g} m from the goal {c.reference.goal}")


def run_sampled_fast(controller: DFLController, plant: Plant, initial: CarState, u1: float,
                     p1: float, horizon: float, period: float, label: str,
                     progress: object = None, note: object = None) -> Trajectory:
    """:func:`carsim.simulate.run_sampled` through the compiled loop where it can run.

    Same parameters, result and errors as :func:`run_sampled` (``progress`` is only
    honoured by the Python fallback). ``note(text)`` receives the one-line reason when the
    Python loop runs instead (default: printed to stderr).
    """
    from carsim.simulate import run_sampled

    say = note if note is not None else (lambda s: print(s, file=sys.stderr))
    reason = unsupported_reason(controller, plant)
    if reason is None:
        try:
            control_steps(period, plant.timestep)  # type: ignore[attr-defined]
        except Exception:  # noqa: BLE001 - the Python loop raises the proper error
            reason = "the control period is not a multiple of the timestep"
    if reason is not None:
        say(f"carsim.fast: Python loop for {label!r}: {reason}")
        return run_sampled(controller, plant, initial, u1, p1, horizon, period, label,
                           progress)  # type: ignore[arg-type]
    w_from_steering(initial.psi, controller.params.M)  # the checks of run_sampled
    if not math.isfinite(u1):
        return run_sampled(controller, plant, initial, u1, p1, horizon, period, label)
    t = time_grid(horizon, period)
    n = len(t)
    meas = plant.reset(initial, u1)
    controller.reset(meas, u1, p1)
    arr = _plant_arrays(plant)
    b = arr.binding
    ps, pn, ring, normals = _plant_state(plant, n)
    kind, rp, breaks, coef = reference_arrays(controller.reference)  # type: ignore[misc]
    cf, cs, gains = _controller_arrays(controller)
    nq = b.qpos.shape[0]
    state, measured = np.empty((n, 4)), np.empty((n, 4))
    cmds, diag = np.empty((n, 5)), np.empty((n, len(DIAG_NAMES)))
    qlog, ev = np.empty((n, nq)), np.empty((n, 4))
    meas0 = np.array([meas.x, meas.y, meas.theta, meas.psi])
    nsteps = control_steps(period, plant.timestep)  # type: ignore[attr-defined]
    status, k, nev = closed_loop(
        b.model_ptr, b.data_ptr, b.ctrl, b.qpos, b.sensordata, b.warnings, b.ncon, b.contacts,
        b.con_stride, b.con_geom, arr.tyres, arr.chassis, arr.pf, arr.pi, ps, pn, ring,
        normals, kind, rp,
        breaks, coef, gains, cf, cs, t, float(period), nsteps, meas0, state, measured, cmds,
        diag, qlog, ev)
    if status != OK:
        # Error paths are the Python loop's: re-run it (deterministic) for its exception.
        run_sampled(controller, plant, initial, u1, p1, horizon, period, label)
        raise RuntimeError(
            f"carsim.fast: the compiled loop stopped at instant {k} ({STATUS_TEXT[status]})"
            " but the Python loop completed; please report this as a bug")
    # Hand the final state back, as after the Python loop.
    controller.state.u1, controller.state.p1, controller.state.w = (
        float(cs[CS_U1]), float(cs[CS_P1]), float(cs[CS_W]))
    controller.stopped = bool(cs[CS_STOPPED])
    controller.coasting = bool(cs[CS_COASTING])
    controller.events = [_event(controller, ev[i]) for i in range(nev)]
    _sync_plant(plant, ps, pn, ring)
    names = DIAG_NAMES[:_n_diag(arr)]
    signals = {name: diag[:, i].copy() for i, name in enumerate(names)}
    ref = controller.reference.sample_array(t)
    return Trajectory(label, t, state, measured, cmds[:, :3], cmds[:, 3:], ref,
                      controller.params.M, period, signals, tuple(controller.events), qlog)


def _n_diag(arr: _PlantArrays) -> int:
    return 13 if arr.pi[PI_NLOADS] == 4 else 12


def _sync_plant(plant: object, ps: np.ndarray, pn: np.ndarray, ring: np.ndarray) -> None:
    """Write the compiled plant state back into the Python plant object."""
    p = plant
    p._nstep = int(pn[PN_NSTEP])
    p._heading = float(ps[PS_HEADING])
    p._meas_theta = float(ps[PS_MEAS_THETA])
    if p._latency_steps:
        p._ring = ring
    p._air = [int(v) for v in pn[PN_AIR0:PN_AIR0 + 4]]
    p._airborne = bool(pn[PN_AIRBORNE])
    p._cmd_speed, p._cmd_psi = float(ps[PS_CMD_SPEED]), float(ps[PS_CMD_PSI])
    p._last_cmd = None
    if pn[PN_HAS_LAST]:
        from carsim.plant import Command

        p._last_cmd = Command(0.0, float(ps[PS_LU1]), float(ps[PS_LP1]), float(ps[PS_LMU1]),
                              float(ps[PS_LW]), float(ps[PS_LMU2]), float(ps[PS_LM]))
        p._last_n = int(pn[PN_LAST_N])


__all__ = ["DIAG_NAMES", "closed_loop", "run_sampled_fast", "servo_period",
           "unsupported_reason"]
