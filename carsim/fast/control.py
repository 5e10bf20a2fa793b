"""The compiled controller: :class:`carsim.controller.DFLController` over arrays.

:func:`update` is :meth:`DFLController.update` at one measurement (law (27), compensator,
singularity policy), operation for operation, over the controller's constants ``cf`` and
its state ``cs`` (:func:`controller_arrays`); it writes events as rows of numbers, which
:func:`hand_back` turns into the Python controller's :class:`PolicyEvent` objects (their
messages built by :mod:`carsim.controller` itself). Both compiled loops
(:mod:`carsim.fast.loop`, :mod:`carsim.fast.kinematic`) call it.
"""

from __future__ import annotations

import math

import numpy as np

from carsim.controller import DFLController, coast_event, parked_event
from carsim.events import PolicyEvent
from carsim.fast import kernels
from carsim.fast.jit import jit_inline
from carsim.fast.plant import ERR_CONTROLLER, ERR_REFERENCE, OK, tanh_reusing

#: Event kinds written by the compiled controller.
EV_COAST_START, EV_COAST_END, EV_PARKED_SLOW, EV_PARKED_LIMIT = range(4)

# Controller constants CF (floats) and controller state CS (floats).
(CF_L, CF_M, CF_MIN_SPEED, CF_GOAL_TOL, CF_MARGIN, CF_GX, CF_GY, CF_HAS_GOAL, CF_RAISE,
 CF_MEASURED_W) = range(10)
CS_U1, CS_P1, CS_W, CS_STOPPED, CS_COASTING = range(5)


@jit_inline
def _park(cf: np.ndarray, cs: np.ndarray, x: float, y: float) -> tuple[bool, float]:
    if cf[CF_HAS_GOAL] == 0.0:
        return False, 0.0
    dist = kernels.hypot(x - cf[CF_GX], y - cf[CF_GY])
    if dist > cf[CF_GOAL_TOL]:
        return False, dist
    cs[CS_STOPPED] = 1.0
    return True, dist


@jit_inline
def law(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray, gains: np.ndarray,
        cf: np.ndarray, cs: np.ndarray, t: float, x: float, y: float, theta: float, w: float,
        u1: float, p1: float, ev: np.ndarray, nev: int, tanh_arg: float,
        tanh_val: float) -> tuple[int, float, float, int]:
    """:meth:`DFLController.law`: ``(status, mu1, mu2, number of events)``.

    An event is a row ``(t, kind, |u1|, distance to the goal)`` of ``ev``. ``tanh_val`` is
    ``tanh(tanh_arg)``, already computed: it stands for ``tanh(w)`` when ``w`` is
    ``tanh_arg``.
    """
    if cs[CS_STOPPED] != 0.0:
        return OK, 0.0, 0.0, nev
    tw = tanh_reusing(w, tanh_arg, tanh_val)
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


@jit_inline
def update(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
           gains: np.ndarray, cf: np.ndarray, cs: np.ndarray, t: float, x: float, y: float,
           theta: float, psi: float, period: float, cmds: np.ndarray, k: int, ev: np.ndarray,
           nev: int, tanh_arg: float = math.nan,
           tanh_val: float = math.nan) -> tuple[int, int]:
    """:meth:`DFLController.update` at a measurement: ``(status, number of events)``.

    Writes the command ``(u1, p1, w, mu1, mu2)`` into row ``k`` of ``cmds`` and advances the
    compensator state ``cs`` to the end of the period.
    """
    M = cf[CF_M]
    if cf[CF_MEASURED_W] != 0.0:
        limit = M * (1.0 - cf[CF_MARGIN])
        pm = max(-limit, min(limit, psi))
        if not -M < pm < M:
            return ERR_CONTROLLER, nev
        cs[CS_W] = math.atanh(pm / M)
    st, mu1, mu2, nev = law(kind, rp, breaks, coef, gains, cf, cs, t, x, y, theta,
                            cs[CS_W], cs[CS_U1], cs[CS_P1], ev, nev, tanh_arg, tanh_val)
    if st != OK:
        return st, nev
    if cs[CS_STOPPED] != 0.0:
        cs[CS_U1] = 0.0
        cs[CS_P1] = 0.0
    cu1, cp1, cw = cs[CS_U1], cs[CS_P1], cs[CS_W]
    # Rows written by index, not through a view: a view costs the runtime two atomic
    # reference-count updates per period.
    cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], cmds[k, 4] = cu1, cp1, cw, mu1, mu2
    T = period
    cs[CS_U1] = cu1 + T * (cp1 + 0.5 * mu1 * T)
    cs[CS_P1] = cp1 + mu1 * T
    cs[CS_W] = cw + mu2 * T
    return OK, nev



def controller_arrays(c: DFLController) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(cf, cs, gains)`` of a reset controller: constants, compensator state, gains."""
    pol = c.policy
    goal = c.reference.goal
    cf = np.array([c.params.L, c.params.M, pol.min_speed, pol.goal_tolerance,
                   pol.steering_margin, goal[0] if goal else 0.0, goal[1] if goal else 0.0,
                   1.0 if goal is not None else 0.0, 1.0 if pol.on_zero_speed == "raise" else 0.0,
                   1.0 if c.w_source == "measured" else 0.0])
    cs = np.array([c.state.u1, c.state.p1, c.state.w, 0.0, 0.0])
    gains = np.array([*c.gains.x, *c.gains.y])
    return cf, cs, gains


def policy_event(c: DFLController, row: np.ndarray) -> PolicyEvent:
    """The :class:`PolicyEvent` the Python controller writes for a compiled event row."""
    t, kind, u1abs, dist = float(row[0]), int(row[1]), float(row[2]), float(row[3])
    if kind in (EV_COAST_START, EV_COAST_END):
        return coast_event(t, u1abs, start=kind == EV_COAST_START)
    goal = c.reference.goal
    assert goal is not None  # the compiled controller parks only with a goal
    return parked_event(t, u1abs, dist, goal, c.policy.min_speed,
                        at_limit=kind == EV_PARKED_LIMIT)


def hand_back(c: DFLController, cs: np.ndarray, ev: np.ndarray, nev: int) -> None:
    """Write the compiled controller's final state and its ``nev`` events back into ``c``."""
    c.state.u1, c.state.p1, c.state.w = float(cs[CS_U1]), float(cs[CS_P1]), float(cs[CS_W])
    c.stopped, c.coasting = bool(cs[CS_STOPPED]), bool(cs[CS_COASTING])
    c.events = [policy_event(c, ev[i]) for i in range(nev)]


__all__ = ["CF_M", "CF_MEASURED_W", "CS_COASTING", "CS_P1", "CS_STOPPED", "CS_U1", "CS_W",
           "controller_arrays", "hand_back", "law", "policy_event", "update"]
