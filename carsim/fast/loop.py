"""The compiled per-period loop of the sampled-data closed loop on the MuJoCo plant.

:func:`closed_loop` (numba, ``nogil``) runs a whole run: at every control instant it logs the
true state, the measurement, ``qpos`` and the plant diagnostics, evaluates the controller
(law (27), compensator, singularity policy) and, except at the last instant, applies the
command profile at every physics step (drive target, ``tanh`` steering profile, then either
Ackermann knuckle angles with velocity feed-forward or, in the ``"linkage"`` variant, the
steering-column target) and steps MuJoCo through ``mj_step2`` / ``mj_step1`` called from
compiled code (:mod:`carsim.fast.mjbind`), guarded so that a MuJoCo error returns a status
instead of ending the process (:mod:`carsim.fast.guard`). It is a transcription of
:func:`carsim.simulate.run_sampled` driving :class:`carsim.physics.MujocoPlant` (or its
subclass :class:`carsim.physics.linkage.LinkagePlant`) and
:class:`carsim.controller.DFLController`, operation for operation, so that the logs are the
Python loop's bit for bit (tests/test_fast_loop.py). The plant's per-step and per-period
functions are in :mod:`carsim.fast.plant`.

:func:`run_sampled_fast` is the Python driver with :func:`run_sampled`'s signature. It runs
what the compiled loop supports (both steering variants, the built-in reference kinds; noise
and latency included; MuJoCo's contact tyres and the magic-formula tyres, whose per-step
tyre state travels in the plant record; :func:`unsupported_reason` says why not) and
refuses anything else: :func:`carsim.fast.dispatch.run_sampled_auto` chooses the loop.
The plant's and the controller's constants go in as named records
(:class:`~carsim.fast.plant.PlantConstants`,
:class:`~carsim.fast.control.ControllerConstants`), their run state as numpy records
(:data:`~carsim.fast.plant.PLANT_STATE`, :data:`~carsim.fast.control.CONTROLLER_STATE`)
written in place and handed back to the Python objects at the end. Any failure inside the
compiled loop (singular controller, MuJoCo warning or error,
airborne wheel, tilt, non-finite value) makes it re-run the Python loop, which raises the
error with its usual message: error paths are never re-implemented.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from carsim.console import ProgressFn
from carsim.controller import DFLController
from carsim.fast import guard
from carsim.fast.control import ControllerConstants, controller_arrays, hand_back, update
from carsim.fast.jit import jit_loop, jit_with
from carsim.fast.mjbind import Binding, bind, timers_paused
from carsim.fast.plant import (
    DIAG_NAMES,
    ERR_STATE,
    OK,
    PLANT_STATE,
    STATUS_TEXT,
    PlantConstants,
    TyreStepConstants,
    diagnostics,
    finish,
    make_record,
    servo_period,
    servo_period_contact,
    true_state,
    tyre_step_constants,
)
from carsim.fast.reference import reference_arrays, reference_log
from carsim.kinematics import CarState
from carsim.physics.loop_view import (
    LoopConstants,
    LoopState,
    draw_noise,
    loop_constants,
    loop_state,
    restore_loop_state,
)
from carsim.plant import Command, Plant
from carsim.simulate import check_initial, run_sampled
from carsim.timing import control_steps, time_grid
from carsim.trajectory import Trajectory

if TYPE_CHECKING:
    from carsim.physics import MujocoPlant


# --------------------------------------------------------------------------- the run


@jit_loop
def closed_loop(mp: int, dp: int, ctrl: np.ndarray, qpos: np.ndarray, sd: np.ndarray,
                warnings: np.ndarray, ncon: np.ndarray, contacts: np.ndarray, cst: int,
                cgeom: int, tyres: np.ndarray, chassis: np.ndarray, pc: PlantConstants,
                plant_state: np.ndarray, ring: np.ndarray,
                normals: np.ndarray, kind: int, rp: np.ndarray,
                breaks: np.ndarray, coef: np.ndarray, wrap: np.ndarray,
                gains: np.ndarray, cc: ControllerConstants, controller_state: np.ndarray,
                times: np.ndarray, period: float, nsteps: int,
                meas0: np.ndarray, state: np.ndarray, measured: np.ndarray,
                cmds: np.ndarray, diag: np.ndarray, qlog: np.ndarray,
                ev: np.ndarray, k0: int, k1: int, nev: int, tc: TyreStepConstants,
                qvel: np.ndarray, xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray,
                xfrc: np.ndarray, cvel: np.ndarray,
                scom: np.ndarray) -> tuple[int, int, int]:
    """Instants ``k0 <= k < k1`` of the run (:func:`carsim.simulate.run_sampled`).

    Returns ``(status, instant reached, events so far)``. Logs into the preallocated
    ``state``, ``measured`` (N, 4), ``cmds`` (N, 5: u1, p1, w, mu1, mu2), ``diag``
    (len(DIAG_NAMES), N: a row per signal, each a contiguous array), ``qlog`` (N, nq),
    ``ev`` (N, 4); ``meas0`` (4,) holds the measurement of instant ``k0`` and, on return,
    that of the next instant, so that a run can be made of consecutive calls (``nev``
    events so far carried along). ``tc`` and the views after it: the magic-formula tyre
    step (:func:`carsim.fast.plant.tyre_step`).
    """
    n = times.shape[0]
    mx, my, mth, mpsi = meas0[0], meas0[1], meas0[2], meas0[3]
    M = cc.M
    ps, cs = plant_state[0], controller_state[0]  # the records, written in place
    nq = qpos.shape[0]
    for k in range(k0, k1):
        x, y, th, psi = true_state(qpos, sd, pc, ps)
        if not math.isfinite(x + y + th + psi):
            return ERR_STATE, k, nev
        state[k, 0], state[k, 1], state[k, 2], state[k, 3] = x, y, th, psi
        measured[k, 0], measured[k, 1], measured[k, 2], measured[k, 3] = mx, my, mth, mpsi
        for i in range(nq):
            qlog[k, i] = qpos[i]
        diagnostics(sd, pc, ps, diag, k)
        st, nev = update(kind, rp, breaks, coef, wrap, gains, cc, cs, times[k], mx, my, mth,
                         mpsi, period, cmds, k, ev, nev, ps.tanh_arg, ps.tanh_val)
        if st != OK:
            return st, k, nev
        if k + 1 < n:
            cu1, cp1, cw, mu1, mu2 = cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], cmds[k, 4]
            st = servo_period(mp, dp, ctrl, ncon, contacts, cst, cgeom, tyres, chassis, pc,
                              ps, sd, ring, cu1, cp1, mu1, cw, mu2, M, nsteps, tc, qvel,
                              xaxis, xpos, xipos, xfrc, cvel, scom)
            if st != OK:
                return st, k, nev
            st, mx, my, mth, mpsi = finish(sd, warnings, pc, ps, ring, normals, cu1, cp1, mu1,
                                           cw, mu2, M, nsteps)
            if st != OK:
                return st, k, nev
    meas0[0], meas0[1], meas0[2], meas0[3] = mx, my, mth, mpsi
    return OK, k1, nev


#: :func:`closed_loop` for MuJoCo's contact tyres (``tc.on`` unset): the same source over
#: :func:`carsim.fast.plant.servo_period_contact`, without the magic-formula tyre step.
#: numba compiles a variant at its first call: a run compiles only the one it needs.
closed_loop_contact = jit_with(closed_loop.py_func, loop=True, name="closed_loop_contact",
                               servo_period=servo_period_contact)


def loop_of(arr: PlantArrays) -> Any:
    """The compiled loop variant for this plant's tyres."""
    return closed_loop if arr.tc.on else closed_loop_contact


# --------------------------------------------------------------------------- Python glue


@functools.cache
def _plant_types() -> tuple[type, type]:
    """``(MujocoPlant, LinkagePlant)``, imported once (carsim.physics imports them lazily,
    through its module ``__getattr__``, at every ``from carsim.physics import``)."""
    from carsim.physics import LinkagePlant, MujocoPlant

    return MujocoPlant, LinkagePlant


def unsupported_reason(controller: object, plant: object,
                       period: float | None = None) -> str | None:
    """Why the compiled loop cannot run this pair (``None`` if it can), at ``period`` [s]."""
    # Exact types only: a subclass may override the per-step loop or a steering hook.
    if type(plant) not in _plant_types():
        return f"plant {type(plant).__name__} is not the MuJoCo plant"
    if type(controller) is not DFLController:
        return f"controller {type(controller).__name__} is not DFLController"
    if reference_arrays(controller.reference) is None:
        return (f"reference {type(controller.reference).__name__} is not a built-in kind"
                " (nor one rescaled)")
    return plant_unsupported_reason(plant, period)


def plant_unsupported_reason(plant: object, period: float | None = None) -> str | None:
    """Why the compiled plant functions cannot step this plant (``None`` if they can)."""
    if type(plant) not in _plant_types():
        return f"plant {type(plant).__name__} is not the MuJoCo plant"
    mp = cast("MujocoPlant", plant)  # exactly MujocoPlant or LinkagePlant
    # The plant's structure is fixed at construction: checked once per plant object.
    if "_fast_structure" not in mp.__dict__:
        mp._fast_structure = _structure_reason(mp)  # type: ignore[attr-defined]
    if mp._fast_structure is not None:  # type: ignore[attr-defined]
        return mp._fast_structure  # type: ignore[attr-defined,no-any-return]
    if period is not None:
        try:
            control_steps(period, mp.timestep)
        except Exception:  # noqa: BLE001 - the Python loop raises the proper error
            return "the control period is not a multiple of the timestep"
    return None


def _structure_reason(plant: MujocoPlant) -> str | None:
    """Why this plant's car does not fit the compiled loop (``None``: it does)."""
    try:
        c = loop_constants(plant)
    except AttributeError as exc:  # a plant object patched or built around __init__
        return f"carsim.physics.loop_view cannot read the plant ({exc})"
    if len(c.tyres) != 4:
        return "the car does not have 4 tyres"
    if plant.config.tyre not in ("contact", "magic_formula"):
        return f"tyre = {plant.config.tyre!r} (that tyre step is not compiled)"
    if plant.tyres is not None and len(
            {int(plant.model.body_rootid[b]) for b in plant.tyres.constants().bodies}) != 1:
        return "the wheels are not all on one root body (the compiled tyre step reads one)"
    names = tuple(plant.diagnostics())
    if names != DIAG_NAMES[:len(names)] or len(names) < 12:
        return f"plant diagnostics {names} differ from the compiled set"
    return None


@dataclass
class PlantArrays:
    """What the compiled loop needs of a plant, fixed once it is built.

    ``constants`` as read from it, ``binding`` its raw MuJoCo views, ``tyres`` the tyre
    geoms (4,), ``chassis`` a flag per geom (ngeom,), ``pc`` the compiled constants,
    ``tc`` the tyre step's (:func:`carsim.fast.plant.tyre_step_constants`).
    """

    constants: LoopConstants
    binding: Binding
    tyres: np.ndarray
    chassis: np.ndarray
    pc: PlantConstants
    tc: TyreStepConstants


def plant_arrays(plant: MujocoPlant) -> PlantArrays:
    """Constants of a :class:`MujocoPlant` for the compiled functions (cached on it)."""
    cached = getattr(plant, "_fast_arrays", None)
    if cached is not None:
        return cached
    c = loop_constants(plant)
    m = plant.model
    chassis = np.zeros(m.ngeom, dtype=np.bool_)
    chassis[list(c.chassis_geoms)] = True
    loads = list(c.wheel_loads) + [0] * (4 - len(c.wheel_loads))
    if len(loads) != 4 or len(c.noise_std) != 4:
        raise ValueError(f"carsim.fast: {len(c.wheel_loads)} wheel load sensors and"
                         f" {len(c.noise_std)} noise values; the compiled plant reads 0 or 4"
                         " and 4")
    sx, sy, st, sp = c.noise_std
    # Linkage variant: the column's sensor is entry 6 of the block, its qpos the true psi.
    pc = make_record(
        PlantConstants, dt=c.timestep, inv_r=c.inv_drive_radius, c=c.half_track_ratio,
        ff=c.steer_feedforward, tff=c.drive_feedforward, lead=c.drive_lead, pmax=c.steer_limit,
        cos_tilt=c.cos_tilt_limit, drive_r=c.drive_radius, sx=sx, sy=sy, st=st, sp=sp,
        noisy=bool(c.noisy), ia=c.drive_actuator, il=c.steer_actuators[0],
        ir=c.steer_actuators[-1], nw=len(c.tyres), qr=c.root_qpos, qk0=c.knuckle_qpos[0],
        qk1=c.knuckle_qpos[1], blk=c.block, iv=c.rear_velocity, ifv=c.front_velocity,
        ig=c.gyro, idiff=c.differential_rate, idrive=c.drive_force,
        air_steps=c.airborne_steps, nloads=len(c.wheel_loads),
        loads=(loads[0], loads[1], loads[2], loads[3]), lat=c.latency_steps,
        linkage=bool(c.linkage), s6=c.column_sensor if c.linkage else c.block + 6,
        qsteer=c.column_qpos if c.linkage else 0)
    tyres = plant.tyres.constants() if plant.tyres is not None else None
    tc = tyre_step_constants(tyres, int(m.body_rootid[tyres.bodies[0]]) if tyres else 0)
    arrays = PlantArrays(c, bind(m, plant.data), np.array(c.tyres, dtype=np.int64), chassis,
                         pc, tc)
    plant._fast_arrays = arrays  # type: ignore[attr-defined]
    return arrays


def plant_state(plant: MujocoPlant, arr: PlantArrays,
                n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mutable plant state right after :meth:`MujocoPlant.reset`: ``state, ring, normals``.

    ``state`` is a one-element :data:`PLANT_STATE` array (the compiled loop writes its
    record), ``ring`` the latency ring; ``normals`` are the ``n - 1`` noise draws of a run of
    ``n`` instants, taken from the plant's generator now (it ends where the Python loop
    would leave it).
    """
    st = loop_state(plant)
    ps = np.zeros(1, dtype=PLANT_STATE)
    r = ps[0]
    r["heading"], r["meas_theta"] = st.heading, st.measured_heading
    r["cmd_speed"], r["cmd_psi"] = st.commanded_speed, st.commanded_steering
    r["nstep"], r["airborne"], r["air"] = st.step, int(st.airborne), st.air_steps
    if plant.tyres is not None:
        r["tslip"], r["tlast"] = plant.tyres.state, plant.tyres.last
    ring = st.latency_ring if st.latency_ring is not None else np.zeros((1, 11))
    noisy = arr.constants.noisy
    normals = draw_noise(plant, n - 1) if noisy and n > 1 else np.zeros((1, 4))
    return ps, ring, normals


def run_sampled_fast(controller: DFLController, plant: Plant, initial: CarState, u1: float,
                     p1: float, horizon: float, period: float, label: str,
                     progress: ProgressFn | None = None) -> Trajectory:
    """:func:`carsim.simulate.run_sampled` through the compiled loop.

    Same parameters, result and errors as :func:`run_sampled` (``progress`` is called
    about 100 times per run, as by :func:`run_sampled`). The pair must be one the loop
    supports (:func:`unsupported_reason` is ``None``; else :class:`ValueError`):
    :func:`carsim.fast.dispatch.run_sampled_auto` chooses the loop of a run.
    """
    reason = unsupported_reason(controller, plant, period)
    if reason is not None:
        raise ValueError(f"run_sampled_fast cannot run this pair: {reason}; use"
                         " carsim.fast.dispatch.run_sampled_auto, which falls back")
    mp = cast("MujocoPlant", plant)  # unsupported_reason checked the type
    check_initial(controller, initial, u1)
    t = time_grid(horizon, period)
    n = len(t)
    meas = plant.reset(initial, u1)
    controller.reset(meas, u1, p1)
    arr = plant_arrays(mp)
    b = arr.binding
    ps, ring, normals = plant_state(mp, arr, n)
    kind, rp, breaks, coef, wrap = reference_arrays(  # type: ignore[misc]
        controller.reference)
    cc, cs, gains = controller_arrays(controller)
    nq = b.qpos.shape[0]
    state, measured = np.empty((n, 4)), np.empty((n, 4))
    cmds, diag = np.empty((n, 5)), np.empty((len(DIAG_NAMES), n))
    qlog, ev = np.empty((n, nq)), np.empty((n, 4))
    meas0 = np.array([meas.x, meas.y, meas.theta, meas.psi])
    nsteps = control_steps(period, plant.timestep)  # type: ignore[attr-defined]
    # With a progress callback the run is made of ~100 consecutive calls (as run_sampled
    # reports), else of one.
    chunk = max(1, n // 100) if progress is not None else n
    run = loop_of(arr)
    status, k, nev = OK, 0, 0
    while status == OK and k < n:
        k1 = min(n, k + chunk)
        with timers_paused(), guard.installed():
            status, k, nev = run(
                b.model_ptr, b.data_ptr, b.ctrl, b.qpos, b.sensordata, b.warnings, b.ncon,
                b.contacts, b.con_stride, b.con_geom, arr.tyres, arr.chassis, arr.pc, ps,
                ring, normals, kind, rp, breaks, coef, wrap, gains, cc, cs, t,
                float(period), nsteps, meas0, state, measured, cmds, diag, qlog, ev, k, k1,
                nev, arr.tc, b.qvel, b.xaxis, b.xpos, b.xipos, b.xfrc_applied, b.cvel,
                b.subtree_com)
        if progress is not None and status == OK:
            progress(float(t[k1 - 1]), horizon)  # type: ignore[operator]
    if status != OK:
        # Error paths are the Python loop's: re-run it (deterministic) for its exception.
        run_sampled(controller, plant, initial, u1, p1, horizon, period, label)
        raise RuntimeError(
            f"carsim.fast: the compiled loop stopped at instant {k} ({STATUS_TEXT[status]})"
            " but the Python loop completed; please report this as a bug")
    # Hand the final state back, as after the Python loop.
    hand_back(controller, cs, ev, nev)
    sync_plant(mp, arr, ps, ring)
    names = DIAG_NAMES[:n_diag(arr)]
    signals = {name: diag[i] for i, name in enumerate(names)}
    ref = reference_log(controller.reference, t)
    return Trajectory(label, t, state, measured, cmds[:, :3], cmds[:, 3:], ref,
                      controller.params.M, period, signals, tuple(controller.events), qlog)


def n_diag(arr: PlantArrays) -> int:
    return 13 if arr.pc.nloads == 4 else 12


def sync_plant(plant: MujocoPlant, arr: PlantArrays, ps: np.ndarray,
                ring: np.ndarray) -> None:
    """Write the compiled plant state back into the Python plant object."""
    r = ps[0]
    if plant.tyres is not None:
        plant.tyres.restore(r["tslip"], r["tlast"])
    last = None
    if r["has_last"]:
        last = Command(0.0, float(r["lu1"]), float(r["lp1"]), float(r["lmu1"]),
                       float(r["lw"]), float(r["lmu2"]), float(r["lm"]))
    restore_loop_state(plant, LoopState(
        step=int(r["nstep"]), heading=float(r["heading"]),
        measured_heading=float(r["meas_theta"]), commanded_speed=float(r["cmd_speed"]),
        commanded_steering=float(r["cmd_psi"]), airborne=bool(r["airborne"]),
        air_steps=[int(v) for v in r["air"]],
        latency_ring=ring if arr.constants.latency_steps else None,
        last_command=last, last_steps=int(r["last_n"]) if last is not None else 0))


__all__ = ["DIAG_NAMES", "PlantArrays", "closed_loop", "closed_loop_contact", "loop_of",
           "plant_arrays", "plant_state", "plant_unsupported_reason", "reference_log",
           "run_sampled_fast", "unsupported_reason"]
