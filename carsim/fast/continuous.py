"""The compiled continuous-time ideal run: :func:`carsim.simulate.run_continuous`, compiled.

:func:`run_continuous_fast` drives :func:`carsim.simulate.integrate_continuous` (the same
segments and policy between them) with two compiled pieces:

* the segment solver: :func:`carsim.fast.dop853.integrate_segment`, scipy's DOP853 with its
  dense output and events ported to numba, the right-hand side the compiled law
  (``nogil``: threads run it in parallel). Its solution agrees with scipy's to rounding,
  not bit for bit (see :mod:`carsim.fast.dop853`);
* the log: :func:`continuous_log_fast`, the dense output on the grid and the law at every
  grid point in compiled calls. Given the same segments it is
  :func:`carsim.simulate.continuous_log` bit for bit (also over scipy's own solution:
  :func:`dense_steps_of` reads scipy's interpolants).

Whatever the compiled integrator cannot finish (a reference sampled outside its range, a
step size below scipy's minimum, an event root it cannot bracket) is re-run through the
reference form, whose result or exception is the run's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from carsim.controller import DFLController
from carsim.errors import SimulationError
from carsim.fast import dop853, kernels
from carsim.fast.jit import jit
from carsim.fast.reference import reference_arrays, reference_log
from carsim.kinematics import CarState
from carsim.simulate import (
    CONTINUOUS_ATOL,
    CONTINUOUS_RTOL,
    Segment,
    SegmentResult,
    SegmentSolver,
    integrate_continuous,
    run_continuous,
)
from carsim.trajectory import Trajectory


@dataclass(frozen=True)
class DenseSteps:
    """The dense output of one segment, as scipy's ``OdeSolution`` of DOP853 holds it.

    ``ts`` (m+1,) the breakpoints [s]; step ``i``'s interpolant: its start ``t_old[i]``
    [s], step ``h[i]`` [s], start state ``y_old[i]`` (6,) and coefficients ``F[i]`` (7, 6).
    """

    ts: np.ndarray
    t_old: np.ndarray
    h: np.ndarray
    y_old: np.ndarray
    F: np.ndarray

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """States (6, n) at the times ``t`` (n,) [s], as ``OdeSolution(t)``."""
        tq = np.ascontiguousarray(t, dtype=float)
        out = np.empty((tq.shape[0], dop853.NY))
        dop853.dense_log(self.ts, self.t_old, self.h, self.y_old, self.F, tq, out)
        return out.T


def dense_steps_of(dense: Any) -> DenseSteps:
    """A segment's dense output as :class:`DenseSteps`: itself, or read from scipy's
    ``OdeSolution`` of DOP853 (its breakpoints and its interpolants' coefficients)."""
    if isinstance(dense, DenseSteps):
        return dense
    parts = dense.interpolants
    return DenseSteps(np.asarray(dense.ts, dtype=float),
                      np.array([p.t_old for p in parts], dtype=float),
                      np.array([p.h for p in parts], dtype=float),
                      np.array([p.y_old for p in parts], dtype=float),
                      np.array([p.F for p in parts], dtype=float))


class _FallbackError(Exception):
    """The compiled run cannot finish this run; the reference form runs it."""


def _gains(controller: DFLController) -> np.ndarray:
    return np.array([*controller.gains.x, *controller.gains.y], dtype=float)


def compiled_segment_solver(controller: DFLController) -> SegmentSolver:
    """The segment solver of the compiled run (see :data:`carsim.simulate.SegmentSolver`)."""
    arrays = reference_arrays(controller.reference)
    if arrays is None:
        raise ValueError(f"reference {type(controller.reference).__name__} is not a built-in"
                         " kind; check unsupported_reason first")
    kind, rp, breaks, coef, wrap = arrays
    law = (kind, rp, breaks, coef, wrap, _gains(controller), float(controller.params.L),
           float(controller.params.M))
    min_speed = controller.policy.min_speed
    steer_bound = 1.0 - controller.policy.steering_margin

    def solve(coast: bool, t0: float, s0: np.ndarray, t_bound: float) -> SegmentResult:
        status, t_end, y_end, steering, ts, steps = dop853.integrate_segment(
            coast, law, min_speed, steer_bound, 1.0 if coast else -1.0, float(t0),
            np.ascontiguousarray(s0, dtype=float), float(t_bound), CONTINUOUS_RTOL,
            CONTINUOUS_ATOL)
        if status not in (dop853.REACHED, dop853.EVENT):
            raise _FallbackError(dop853.STATUS_TEXT[status])
        m, ny = len(steps), dop853.NY
        dense = DenseSteps(ts, steps[:, 0].copy(), steps[:, 1].copy(),
                           np.ascontiguousarray(steps[:, 2:2 + ny]),
                           np.ascontiguousarray(steps[:, 2 + ny:]).reshape(m, dop853.N_POWER, ny))
        return (0 if status == dop853.REACHED else 1, "", float(t_end), y_end, bool(steering),
                dense)

    return solve


@jit
def grid_inputs(kind: int, rp: np.ndarray, breaks: np.ndarray, coef: np.ndarray,
                wrap: np.ndarray, gains: np.ndarray, L: float, M: float, min_speed: float,
                t: np.ndarray, states: np.ndarray, stopped_from: float, inputs: np.ndarray,
                psi: np.ndarray) -> bool:
    """The law's inputs (N, 2) and the steering angle ``psi`` (N,) [rad] at every instant.

    ``states`` (N, 6) on the grid ``t`` (N,) [s]; zero inputs from ``stopped_from`` [s] on;
    the coasting law where ``|u1| < min_speed``. The operations of
    :func:`carsim.simulate.continuous_log`. ``False`` if the waypoint reference was sampled
    outside its range (``inputs`` is then incomplete).
    """
    for i in range(t.shape[0]):
        w = states[i, 3]
        psi[i] = M * math.tanh(w)
        ti = t[i]
        if ti >= stopped_from:
            inputs[i, 0], inputs[i, 1] = 0.0, 0.0
            continue
        th, u1 = states[i, 2], states[i, 4]
        c, s = math.cos(th), math.sin(th)
        tw = math.tanh(w)
        b1, b2 = kernels.demanded_cs(kind, rp, breaks, coef, wrap, gains, ti, states[i, 0],
                                     states[i, 1], c, s, kernels.eta1_t(tw, L, M), u1,
                                     states[i, 5])
        if math.isnan(b1) and kind == kernels.REF_WAYPOINTS:
            return False
        if abs(u1) < min_speed:
            mu1, mu2 = kernels.coast_inputs_cs(c, s, b1, b2)
        else:
            mu1, mu2 = kernels.tracking_inputs_cs(c, s, kernels.beta_t(w, tw, L, M), u1, b1,
                                                  b2)
        inputs[i, 0], inputs[i, 1] = mu1, mu2
    return True


def continuous_log_fast(controller: DFLController, segments: list[Segment],
                        t_grid: np.ndarray, horizon: float, label: str,
                        check_finite: bool = True) -> Trajectory:
    """:func:`carsim.simulate.continuous_log` in compiled calls, bit for bit."""
    params = controller.params
    arrays = reference_arrays(controller.reference)
    if arrays is None:
        raise _FallbackError(f"reference {type(controller.reference).__name__} is not built-in")
    kind, rp, breaks, coef, wrap = arrays
    n = len(t_grid)
    states = np.empty((n, dop853.NY))
    done = np.zeros(n, dtype=bool)
    for _, end, seg in segments:
        idx = np.flatnonzero(~done & (t_grid <= end + 1e-12))
        if seg is segments[-1][2]:
            idx = np.flatnonzero(~done)
        if len(idx):
            # The grid and the segments are in time order: idx is a range of the grid.
            i0, i1 = int(idx[0]), int(idx[-1]) + 1
            assert i1 - i0 == len(idx)
            if isinstance(seg, np.ndarray):
                states[i0:i1] = seg
            else:
                d = dense_steps_of(seg)
                dop853.dense_log(d.ts, d.t_old, d.h, d.y_old, d.F,
                                 np.minimum(t_grid[i0:i1], end), states[i0:i1])
            done[i0:i1] = True
    if check_finite and not np.all(np.isfinite(states)):
        raise SimulationError(horizon, "continuous closed loop produced non-finite states")
    state = np.empty((n, 4))
    state[:, :3] = states[:, :3]
    inputs, psi = np.empty((n, 2)), state[:, 3]
    stopped_from = next((s for s, _, seg in segments if isinstance(seg, np.ndarray)), math.inf)
    t_c = np.ascontiguousarray(t_grid, dtype=float)
    if not grid_inputs(kind, rp, breaks, coef, wrap, _gains(controller), params.L, params.M,
                       controller.policy.min_speed, t_c, states, float(stopped_from), inputs,
                       psi):
        raise _FallbackError("reference sampled outside its time range")
    ref = reference_log(controller.reference, t_grid)
    return Trajectory(label, t_grid, state, state.copy(), states[:, 3:6][:, [1, 2, 0]],
                      inputs, ref, params.M, None, {}, tuple(controller.events))


def unsupported_reason(controller: object) -> str | None:
    """Why the compiled continuous run cannot run this controller (``None`` if it can)."""
    if type(controller) is not DFLController:
        return f"controller {type(controller).__name__} is not DFLController"
    if reference_arrays(controller.reference) is None:
        return (f"reference {type(controller.reference).__name__} is not a built-in kind"
                " (nor one rescaled)")
    return None


def run_continuous_fast(controller: DFLController, initial: CarState, u1: float, p1: float,
                        horizon: float, period: float, label: str) -> Trajectory:
    """:func:`carsim.simulate.run_continuous` compiled (the caller checks
    :func:`unsupported_reason` first).

    Same policy, events and errors; the solution agrees with the reference form's to the
    rounding of the integration (see :mod:`carsim.fast.dop853`). A run the compiled
    integrator cannot finish is re-run by the reference form, whose result or exception
    is returned.
    """
    try:
        return integrate_continuous(controller, initial, u1, p1, horizon, period, label,
                                    compiled_segment_solver(controller), continuous_log_fast)
    except _FallbackError:
        return run_continuous(controller, initial, u1, p1, horizon, period, label)


__all__ = ["DenseSteps", "compiled_segment_solver", "continuous_log_fast", "dense_steps_of",
           "grid_inputs", "run_continuous_fast", "unsupported_reason"]
