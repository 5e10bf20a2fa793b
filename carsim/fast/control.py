"""The compiled controller: :class:`carsim.controller.DFLController` over arrays.

:func:`update` is :meth:`DFLController.update` at one measurement (law (27), compensator,
singularity policy), operation for operation, over the controller's constants ``cc``
(:class:`ControllerConstants`) and its state ``cs`` (a :data:`CONTROLLER_STATE` record;
both from :func:`controller_arrays`); it writes events as rows of numbers, which
:func:`hand_back` turns into the Python controller's :class:`PolicyEvent` objects (their
messages built by :mod:`carsim.controller` itself). Both compiled loops
(:mod:`carsim.fast.loop`, :mod:`carsim.fast.kinematic`) call it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from carsim.controller import DFLController, coast_event, parked_event
from carsim.events import PolicyEvent
from carsim.fast import kernels
from carsim.fast.jit import jit_inline
from carsim.fast.plant import (
    ERR_CONTROLLER,
    ERR_REFERENCE,
    OK,
    Record,
    make_record,
    tanh_reusing,
)

#: Event kinds written by the compiled controller.
EV_COAST_START, EV_COAST_END, EV_PARKED_SLOW, EV_PARKED_LIMIT = range(4)



class ControllerConstants(NamedTuple):
    """The controller's constants as the compiled law reads them.

    ``L``, ``M``: wheelbase [m] and steering limit [rad]; the policy's ``min_speed`` [m/s],
    ``goal_tol`` [m] and ``margin`` (steering margin); ``(gx, gy)`` the reference's goal
    [m] when ``has_goal``; ``raise_when_slow``: ``on_zero_speed == "raise"``;
    ``measured_w``: ``w_source == "measured"``.
    """

    L: float
    M: float
    min_speed: float
    goal_tol: float
    margin: float
    gx: float
    gy: float
    has_goal: bool
    raise_when_slow: bool
    measured_w: bool


#: The compensator state of the compiled controller, one record (written in place):
#: ``u1`` [m/s], ``p1`` [m/s^2], ``w``, and the policy's ``stopped`` and ``coasting``.
CONTROLLER_STATE = np.dtype([("u1", "f8"), ("p1", "f8"), ("w", "f8"), ("stopped", "?"),
                             ("coasting", "?")], align=True)


@jit_inline
def _park(cc: ControllerConstants, cs: Record, x: float, y: float) -> tuple[bool, float]:
    if not cc.has_goal:
        return False, 0.0
    dist = kernels.hypot(x - cc.gx, y - cc.gy)
    if dist > cc.goal_tol:
        return False, dist
    cs.stopped = True
    return True, dist


@jit_inline
def law(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray, wrap: np.ndarray,
        gains: np.ndarray,
        cc: ControllerConstants, cs: Record, t: float, x: float, y: float, theta: float,
        w: float, u1: float, p1: float, ev: np.ndarray, nev: int, tanh_arg: float,
        tanh_val: float) -> tuple[int, float, float, int]:
    """:meth:`DFLController.law`: ``(status, mu1, mu2, number of events)``.

    An event is a row ``(t, kind, |u1|, distance to the goal)`` of ``ev``. ``tanh_val`` is
    ``tanh(tanh_arg)``, already computed: it stands for ``tanh(w)`` when ``w`` is
    ``tanh_arg``.
    """
    if cs.stopped:
        return OK, 0.0, 0.0, nev
    tw = tanh_reusing(w, tanh_arg, tanh_val)
    at_limit = abs(tw) >= 1.0 - cc.margin
    slow = abs(u1) < cc.min_speed
    if at_limit:
        parked, dist = _park(cc, cs, x, y)
        if not parked:
            return ERR_CONTROLLER, 0.0, 0.0, nev
        ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_PARKED_LIMIT, abs(u1), dist
        return OK, 0.0, 0.0, nev + 1
    if slow:
        parked, dist = _park(cc, cs, x, y)
        if parked:
            ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_PARKED_SLOW, abs(u1), dist
            return OK, 0.0, 0.0, nev + 1
    c, s = math.cos(theta), math.sin(theta)
    L, M = cc.L, cc.M
    b1, b2 = kernels.demanded_inline(kind, rp, breaks, coef, wrap, gains, t, x, y, c, s,
                                     kernels.eta1_t(tw, L, M), u1, p1)
    if math.isnan(b1) and kind == kernels.REF_WAYPOINTS:
        return ERR_REFERENCE, 0.0, 0.0, nev
    if slow:
        if cc.raise_when_slow:
            return ERR_CONTROLLER, 0.0, 0.0, nev
        if not cs.coasting:
            cs.coasting = True
            ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_COAST_START, abs(u1), 0.0
            nev += 1
        mu1, mu2 = kernels.coast_inputs_cs(c, s, b1, b2)
        return OK, mu1, mu2, nev
    if cs.coasting:
        cs.coasting = False
        ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = t, EV_COAST_END, abs(u1), 0.0
        nev += 1
    mu1, mu2 = kernels.tracking_inputs_cs(c, s, kernels.beta_t(w, tw, L, M), u1, b1, b2)
    if not (math.isfinite(mu1) and math.isfinite(mu2)):
        return ERR_CONTROLLER, 0.0, 0.0, nev
    return OK, mu1, mu2, nev


@jit_inline
def update(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
           wrap: np.ndarray, gains: np.ndarray, cc: ControllerConstants, cs: Record,
           t: float, x: float, y: float, theta: float, psi: float, period: float,
           cmds: np.ndarray, k: int, ev: np.ndarray, nev: int, tanh_arg: float = math.nan,
           tanh_val: float = math.nan) -> tuple[int, int]:
    """:meth:`DFLController.update` at a measurement: ``(status, number of events)``.

    Writes the command ``(u1, p1, w, mu1, mu2)`` into row ``k`` of ``cmds`` and advances the
    compensator state ``cs`` to the end of the period.
    """
    M = cc.M
    if cc.measured_w:
        limit = M * (1.0 - cc.margin)
        pm = max(-limit, min(limit, psi))
        if not -M < pm < M:
            return ERR_CONTROLLER, nev
        cs.w = math.atanh(pm / M)
    st, mu1, mu2, nev = law(kind, rp, breaks, coef, wrap, gains, cc, cs, t, x, y, theta,
                            cs.w, cs.u1, cs.p1, ev, nev, tanh_arg, tanh_val)
    if st != OK:
        return st, nev
    if cs.stopped:
        cs.u1 = 0.0
        cs.p1 = 0.0
    cu1, cp1, cw = cs.u1, cs.p1, cs.w
    # Rows written by index, not through a view: a view costs the runtime two atomic
    # reference-count updates per period.
    cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], cmds[k, 4] = cu1, cp1, cw, mu1, mu2
    T = period
    cs.u1 = cu1 + T * (cp1 + 0.5 * mu1 * T)
    cs.p1 = cp1 + mu1 * T
    cs.w = cw + mu2 * T
    return OK, nev


def controller_arrays(c: DFLController) -> tuple[ControllerConstants, np.ndarray, np.ndarray]:
    """``(cc, cs, gains)`` of a reset controller: constants, compensator state, gains.

    ``cs`` is a one-element :data:`CONTROLLER_STATE` array (the compiled loops write its
    record); ``gains`` ``(kx2, kx1, kx0, ky2, ky1, ky0)``.
    """
    pol = c.policy
    goal = c.reference.goal
    cc = make_record(
        ControllerConstants, L=c.params.L, M=c.params.M, min_speed=pol.min_speed,
        goal_tol=pol.goal_tolerance, margin=pol.steering_margin,
        gx=goal[0] if goal else 0.0, gy=goal[1] if goal else 0.0, has_goal=goal is not None,
        raise_when_slow=pol.on_zero_speed == "raise", measured_w=c.w_source == "measured")
    cs = np.zeros(1, dtype=CONTROLLER_STATE)
    cs[0]["u1"], cs[0]["p1"], cs[0]["w"] = c.state.u1, c.state.p1, c.state.w
    gains = np.array([*c.gains.x, *c.gains.y])
    return cc, cs, gains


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
    r = cs[0]
    c.state.u1, c.state.p1, c.state.w = float(r["u1"]), float(r["p1"]), float(r["w"])
    c.stopped, c.coasting = bool(r["stopped"]), bool(r["coasting"])
    c.events = [policy_event(c, ev[i]) for i in range(nev)]


__all__ = ["CONTROLLER_STATE", "ControllerConstants", "controller_arrays", "hand_back", "law",
           "policy_event", "update"]
