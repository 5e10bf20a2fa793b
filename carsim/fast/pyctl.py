"""The sampled-data loop of a controller written in Python, with the MuJoCo plant compiled.

:func:`run_sampled_pyctl` is :func:`carsim.simulate.run_sampled` for any controller (pure
pursuit, Stanley, LQR, a user's :class:`~carsim.controllers.PythonController`) on the
MuJoCo plant: the controller's ``update`` is called once per control period in Python, and
everything on the plant's side of the period (the per-step loop, the period's checks and
measurement, then the next instant's ground truth, ``qpos`` and diagnostics) is one call of
the compiled :func:`period_log`, built from the very functions of the compiled DFL loop
(:func:`carsim.fast.plant.servo_period`, :func:`~carsim.fast.plant.finish`,
:func:`~carsim.fast.plant.true_state`, :func:`~carsim.fast.plant.diagnostics`). The logs
are the Python loop's bit for bit (tests/test_fast_pyctl.py). Any failure (a status from
the compiled plant, an exception from the controller) re-runs the Python loop, which
raises the error with its usual message and partial log.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numba
import numpy as np

from carsim.console import ProgressFn
from carsim.fast import guard
from carsim.fast.jit import jit_loop
from carsim.fast.loop import (
    n_diag,
    plant_arrays,
    plant_state,
    plant_unsupported_reason,
    sync_plant,
)
from carsim.fast.mjbind import timers_paused
from carsim.fast.plant import (
    DIAG_NAMES,
    ERR_STATE,
    OK,
    STATUS_TEXT,
    PlantConstants,
    TyreStepConstants,
    diagnostics,
    finish,
    servo_period,
    true_state,
)
from carsim.kinematics import CarState
from carsim.plant import Measurement, Plant
from carsim.simulate import SIGNAL_PREFIX, LoopController, check_initial, run_sampled
from carsim.timing import control_steps, time_grid
from carsim.trajectory import Trajectory

if TYPE_CHECKING:
    from carsim.physics import MujocoPlant


@jit_loop
def period_log(mp: int, dp: int, ctrl: np.ndarray, qpos: np.ndarray, sd: np.ndarray,
               warnings: np.ndarray, ncon: np.ndarray, contacts: np.ndarray, cst: int,
               cgeom: int, tyres: np.ndarray, chassis: np.ndarray, pc: PlantConstants,
               plant_state: np.ndarray, ring: np.ndarray, normals: np.ndarray,
               nsteps: int, state: np.ndarray, measured: np.ndarray, cmds: np.ndarray,
               diag: np.ndarray, qlog: np.ndarray, tc: TyreStepConstants, qvel: np.ndarray,
               xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray, xfrc: np.ndarray,
               cvel: np.ndarray, scom: np.ndarray, meas: np.ndarray, u1: float, p1: float,
               mu1: float, w: float, mu2: float, M: float, k: int) -> int:
    """Apply the command of instant ``k - 1`` for one period, then log instant ``k``; a status.

    ``u1, p1, mu1, w, mu2, M``: the command (:class:`carsim.plant.Command`), logged into row
    ``k - 1`` of ``cmds`` (N, 5: u1, p1, w, mu1, mu2); with ``k == 0`` nothing is stepped
    (the instant after the reset). ``meas`` (4,) holds the measurement of instant ``k``
    on return ``(x, y, theta, psi)`` (for ``k == 0``, the reset's, given). ``state``,
    ``measured`` (N, 4), ``diag`` (len(DIAG_NAMES), N) and ``qlog`` (N, nq) get row /
    column ``k`` (as :func:`carsim.fast.loop.closed_loop` logs them).
    """
    ps = plant_state[0]
    if k > 0:
        j = k - 1
        cmds[j, 0], cmds[j, 1], cmds[j, 2], cmds[j, 3], cmds[j, 4] = u1, p1, w, mu1, mu2
        st = servo_period(mp, dp, ctrl, ncon, contacts, cst, cgeom, tyres, chassis, pc, ps,
                          sd, ring, u1, p1, mu1, w, mu2, M, nsteps, tc, qvel, xaxis, xpos,
                          xipos, xfrc, cvel, scom)
        if st != OK:
            return st
        st, mx, my, mth, mpsi = finish(sd, warnings, pc, ps, ring, normals, u1, p1, mu1, w,
                                       mu2, M, nsteps)
        if st != OK:
            return st
        meas[0], meas[1], meas[2], meas[3] = mx, my, mth, mpsi
    x, y, th, psi = true_state(qpos, sd, pc, ps)
    if not math.isfinite(x + y + th + psi):
        return ERR_STATE
    state[k, 0], state[k, 1], state[k, 2], state[k, 3] = x, y, th, psi
    measured[k, 0], measured[k, 1], measured[k, 2], measured[k, 3] = (meas[0], meas[1],
                                                                      meas[2], meas[3])
    for i in range(qpos.shape[0]):
        qlog[k, i] = qpos[i]
    diagnostics(sd, pc, ps, diag, k)
    return OK


def _entry_point(args: tuple[Any, ...]) -> Callable[..., int]:
    """:func:`period_log`'s compiled entry for these arguments (then floats and an int).

    Calling it skips the dispatcher's type resolution of some 40 arguments every period;
    the types are those of the objects given, which every call of the run passes again.
    """
    full = (*args, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    sig = tuple(numba.typeof(a) for a in full)
    if sig not in period_log.overloads:
        period_log.compile(sig)
    return period_log.overloads[sig].entry_point  # type: ignore[no-any-return]


def unsupported_reason(controller: object, plant: object,
                       period: float | None = None) -> str | None:
    """Why :func:`run_sampled_pyctl` cannot run this pair (``None`` if it can).

    The plant must be one the compiled DFL loop runs (:func:`carsim.fast.loop.
    unsupported_reason`); the controller anything with ``reset`` and ``update``.
    """
    from carsim.controller import DFLController

    if isinstance(controller, DFLController):
        return "the DFL controller runs in the compiled loop (carsim.fast.loop)"
    return plant_unsupported_reason(plant, period)


def run_sampled_pyctl(controller: LoopController, plant: Plant, initial: CarState,
                      u1: float, p1: float, horizon: float, period: float, label: str,
                      progress: ProgressFn | None = None) -> Trajectory:
    """:func:`carsim.simulate.run_sampled` with the MuJoCo plant's side compiled.

    Same parameters, result and errors as :func:`run_sampled`; the pair must be one
    :func:`unsupported_reason` accepts (else :class:`ValueError`).
    """
    reason = unsupported_reason(controller, plant, period)
    if reason is not None:
        raise ValueError(f"run_sampled_pyctl cannot run this pair: {reason}; use"
                         " carsim.fast.dispatch.run_sampled_auto, which falls back")
    mp = cast("MujocoPlant", plant)
    check_initial(controller, initial, u1)
    t = time_grid(horizon, period)
    n = len(t)
    meas = plant.reset(initial, u1)
    controller.reset(meas, u1, p1)
    arr = plant_arrays(mp)
    b = arr.binding
    ps, ring, normals = plant_state(mp, arr, n)
    nq = b.qpos.shape[0]
    state, measured = np.empty((n, 4)), np.empty((n, 4))
    cmds, diag = np.empty((n, 5)), np.empty((len(DIAG_NAMES), n))
    qlog = np.empty((n, nq))
    mbuf = np.array([meas.x, meas.y, meas.theta, meas.psi], dtype=np.float64)
    nsteps = control_steps(period, mp.timestep)
    signals_of = getattr(controller, "signals", None)
    ctrl_log: list[dict[str, float]] | None = [] if callable(signals_of) else None
    times = t.tolist()
    report_every = max(1, n // 100)
    args = (b.model_ptr, b.data_ptr, b.ctrl, b.qpos, b.sensordata, b.warnings, b.ncon,
            b.contacts, b.con_stride, b.con_geom, arr.tyres, arr.chassis, arr.pc, ps, ring,
            normals, nsteps, state, measured, cmds, diag, qlog, arr.tc, b.qvel, b.xaxis,
            b.xpos, b.xipos, b.xfrc_applied, b.cvel, b.subtree_com, mbuf)
    step = _entry_point(args)
    status, failed = OK, False
    u1_, p1_, mu1_, w_, mu2_, M_ = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    with timers_paused(), guard.installed():
        try:
            for k in range(n):
                status = step(*args, u1_, p1_, mu1_, w_, mu2_, M_, k)
                if status != OK:
                    break
                if k > 0:
                    x, y, th, psi = mbuf.tolist()
                    meas = Measurement(times[k], x, y, th, psi)
                c = controller.update(meas, period)
                u1_, p1_, mu1_, w_, mu2_, M_ = c.u1, c.p1, c.mu1, c.w, c.mu2, c.M
                if ctrl_log is not None:
                    ctrl_log.append(signals_of())  # type: ignore[misc]
                if progress is not None and k % report_every == 0:
                    progress(times[k], horizon)
            cmds[n - 1] = (u1_, p1_, w_, mu1_, mu2_)
        except Exception:  # noqa: BLE001 - the Python loop raises it with its partial log
            failed = True
    if failed or status != OK:
        run_sampled(controller, plant, initial, u1, p1, horizon, period, label)
        why = "the controller raised" if failed else STATUS_TEXT[status]
        raise RuntimeError(
            f"carsim.fast: the compiled plant stopped ({why}) but the Python loop completed;"
            " please report this as a bug")
    sync_plant(mp, arr, ps, ring)
    names = DIAG_NAMES[:n_diag(arr)]
    signals = {name: diag[i].copy() for i, name in enumerate(names)}
    if ctrl_log:
        keys = list(ctrl_log[0])
        rows = [[row.get(key, math.nan) for key in keys] for row in ctrl_log]
        sig = np.array(rows, dtype=float).reshape(n, len(keys))
        signals.update({SIGNAL_PREFIX + key: sig[:, i].copy() for i, key in enumerate(keys)})
    ref = controller.reference.sample_array(t)
    return Trajectory(label, t, state, measured, cmds[:, :3], cmds[:, 3:], ref,
                      controller.params.M, period, signals, tuple(controller.events), qlog)


__all__ = ["period_log", "run_sampled_pyctl", "unsupported_reason"]
