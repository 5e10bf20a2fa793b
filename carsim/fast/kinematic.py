"""The compiled sampled-data closed loop on the ideal kinematic plant.

:func:`kinematic_loop` (numba, ``nogil``) is :func:`carsim.simulate.run_sampled` driving
:class:`carsim.kinematic_plant.KinematicPlant` with :class:`~carsim.controller.DFLController`:
per instant the state (the measurement is the state: ideal sensors), the controller
(:func:`carsim.fast.control.update`) and the plant's RK4 over the command profile, operation
for operation as ``KinematicPlant.advance`` writes them, so that the logs are the Python
loop's bit for bit (tests/test_fast_kinematic.py). A plant with a sensor model
(:mod:`carsim.sensing`: noise or latency) runs the Python loop (``loops`` says
``"python"``). :func:`run_kinematic_fast` is its Python driver; failures re-run the
Python loop for its exception, as the physics driver does.
"""

from __future__ import annotations

import math

import numpy as np

from carsim.controller import DFLController
from carsim.fast.control import ControllerConstants, controller_arrays, hand_back, update
from carsim.fast.jit import jit_loop
from carsim.fast.plant import ERR_STATE, OK, STATUS_TEXT, tanh_reusing
from carsim.fast.reference import reference_arrays, reference_log
from carsim.kinematic_plant import MAX_SUBSTEP, KinematicPlant
from carsim.kinematics import CarState
from carsim.simulate import check_initial, run_sampled
from carsim.timing import time_grid
from carsim.trajectory import Trajectory


@jit_loop
def kinematic_loop(q: np.ndarray, speed: float, L: float, M: float, nsub: int,
                   h: float, kind: int, rp: np.ndarray, breaks: np.ndarray,
                   coef: np.ndarray, wrap: np.ndarray, gains: np.ndarray,
                   cc: ControllerConstants,
                   controller_state: np.ndarray,
                   times: np.ndarray, period: float, state: np.ndarray, speeds: np.ndarray,
                   cmds: np.ndarray, ev: np.ndarray) -> tuple[int, int, int]:
    """The whole run: ``(status, instant reached, events)``.

    ``q`` (4,) is the plant state ``(x, y, theta, psi)`` after its reset and ``speed`` its
    speed [m/s]; ``nsub`` RK4 substeps of ``h`` [s] per period. Logs into ``state``
    (N, 4), ``speeds`` (N,), ``cmds`` (N, 5), ``ev`` (N, 4).
    """
    n = times.shape[0]
    x, y, th, psi = q[0], q[1], q[2], q[3]
    inv_L = 1.0 / L
    nev = 0
    # The last tanh evaluated (argument, value). The law's tanh(w) at an instant, the first
    # substep's tanh(w + mu2 * 0) and, at the previous instant, the last substep's and the
    # final steering angle's tanh(w + mu2 * T) are usually of the same argument, bit for
    # bit (same_bits decides): one evaluation stands for all of them.
    targ, tval = math.nan, math.nan
    cs = controller_state[0]  # the record, written in place
    compute_w = not cc.measured_w  # else the law takes w from the measurement
    for k in range(n):
        state[k, 0], state[k, 1], state[k, 2], state[k, 3] = x, y, th, psi
        speeds[k] = speed
        if compute_w:
            targ, tval = cs.w, tanh_reusing(cs.w, targ, tval)
        st, nev = update(kind, rp, breaks, coef, wrap, gains, cc, cs, times[k], x, y, th, psi,
                         period, cmds, k, ev, nev, targ, tval)
        if st != OK:
            return st, k, nev
        if k + 1 < n:
            u1, p1, w, mu1, mu2 = cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], cmds[k, 4]
            tau = 0.0
            for _ in range(nsub):
                ta, tm, tb = tau, tau + 0.5 * h, tau + h
                a = w + mu2 * ta
                targ, tval = a, tanh_reusing(a, targ, tval)
                u_a, p_a = u1 + ta * (p1 + 0.5 * mu1 * ta), M * tval
                u_m, p_m = u1 + tm * (p1 + 0.5 * mu1 * tm), M * math.tanh(w + mu2 * tm)
                targ = w + mu2 * tb
                tval = math.tanh(targ)
                u_b, p_b = u1 + tb * (p1 + 0.5 * mu1 * tb), M * tval
                k1t = math.tan(p_a) * u_a * inv_L
                th2 = th + 0.5 * h * k1t
                k2t = math.tan(p_m) * u_m * inv_L
                th3 = th + 0.5 * h * k2t
                k3t = k2t
                th4 = th + h * k3t
                k4t = math.tan(p_b) * u_b * inv_L
                x += h / 6.0 * (math.cos(th) * u_a + 2.0 * math.cos(th2) * u_m
                                + 2.0 * math.cos(th3) * u_m + math.cos(th4) * u_b)
                y += h / 6.0 * (math.sin(th) * u_a + 2.0 * math.sin(th2) * u_m
                                + 2.0 * math.sin(th3) * u_m + math.sin(th4) * u_b)
                th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
                tau += h
            a = w + mu2 * period
            targ, tval = a, tanh_reusing(a, targ, tval)
            psi = M * tval
            speed = u1 + period * (p1 + 0.5 * mu1 * period)
            if not math.isfinite(x + y + th):
                return ERR_STATE, k, nev
    q[0], q[1], q[2], q[3] = x, y, th, psi
    return OK, n, nev


def unsupported_reason(controller: object, plant: object) -> str | None:
    """Why the compiled kinematic loop cannot run this pair (``None`` if it can)."""
    if type(plant) is not KinematicPlant:
        return f"plant {type(plant).__name__} is not the kinematic plant"
    if type(controller) is not DFLController:
        return f"controller {type(controller).__name__} is not DFLController"
    if not plant.ideal_sensors:
        return ("the plant measures through the car's sensor model (noise or latency,"
                " physics.sensing = 'shared'); the compiled kinematic loop has ideal sensors")
    if reference_arrays(controller.reference) is None:
        return (f"reference {type(controller.reference).__name__} is not a built-in kind"
                " (nor one rescaled)")
    return None


def run_kinematic_fast(controller: DFLController, plant: KinematicPlant, initial: CarState,
                       u1: float, p1: float, horizon: float, period: float,
                       label: str) -> Trajectory:
    """:func:`carsim.simulate.run_sampled` on the kinematic plant, compiled.

    The caller checks :func:`unsupported_reason` first. Same result and errors as the
    Python loop (which is re-run for its exception if the compiled loop stops).
    """
    check_initial(controller, initial, u1)
    t = time_grid(horizon, period)
    n = len(t)
    meas = plant.reset(initial, u1)
    controller.reset(meas, u1, p1)
    arrays = reference_arrays(controller.reference)
    assert arrays is not None  # unsupported_reason said so
    kind, rp, breaks, coef, wrap = arrays
    cc, cs, gains = controller_arrays(controller)
    nsub = max(1, math.ceil(period / MAX_SUBSTEP - 1e-9))
    st = plant.true_state()
    q = np.array([st.x, st.y, st.theta, st.psi])
    state, speeds = np.empty((n, 4)), np.empty(n)
    cmds, ev = np.empty((n, 5)), np.empty((n, 4))
    M = controller.params.M
    status, k, nev = kinematic_loop(q, float(u1), plant.params.L, M, nsub,
                                    period / nsub, kind, rp, breaks, coef, wrap, gains, cc, cs,
                                    t, float(period), state, speeds, cmds, ev)
    if status != OK:
        run_sampled(controller, plant, initial, u1, p1, horizon, period, label)
        raise RuntimeError(
            f"carsim.fast: the compiled kinematic loop stopped at instant {k}"
            f" ({STATUS_TEXT[status]}) but the Python loop completed; please report this")
    hand_back(controller, cs, ev, nev)
    if n > 1:  # as after the last advance
        x, y, th, psi = q.tolist()
        plant.restore((x, y, th, psi), float(speeds[n - 1]), float(t[n - 2]) + period)
    ref = reference_log(controller.reference, t)
    return Trajectory(label, t, state, state.copy(), cmds[:, :3], cmds[:, 3:], ref, M, period,
                      {"speed": speeds}, tuple(controller.events), None)


__all__ = ["kinematic_loop", "run_kinematic_fast", "unsupported_reason"]
