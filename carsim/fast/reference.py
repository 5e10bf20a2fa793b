"""The built-in references as arrays for the compiled kernels (:func:`kernels.ref_sample`)."""

from __future__ import annotations

import numpy as np

from carsim.fast import kernels
from carsim.references import (
    CircleReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    ShuttleReference,
    WaypointReference,
)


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
        return (kernels.REF_WAYPOINTS, np.zeros(1), r.breaks, r.coefficients)
    if type(r) is ShuttleReference:
        return kernels.REF_SHUTTLE, np.array([r.amplitude, r.omega, r.x0, r.y0, *r.direction]), \
            empty1, empty2
    return None


def reference_log(reference: object, t: np.ndarray) -> np.ndarray:
    """``reference.sample_array(t)`` (N, 4, 2), bit for bit, compiled where that is exact.

    The waypoint spline is arithmetic only (Horner), which numba evaluates with the same
    operations as numpy, so :func:`kernels.ref_log` gives the same bits at a fraction of the
    cost. The closed-form kinds call ``sin``/``cos``/``exp``, whose numpy versions may be
    vectorised implementations that differ from libm's in the last bit: they stay numpy.
    """
    arrays = reference_arrays(reference)
    if arrays is not None and arrays[0] == kernels.REF_WAYPOINTS:
        kind, rp, breaks, coef = arrays
        tt = np.asarray(t, dtype=float)
        if tt.ndim == 1:
            out = np.empty((tt.shape[0], 4, 2))
            if kernels.ref_log(kind, rp, breaks, coef, tt, out):
                return out
    return reference.sample_array(t)  # type: ignore[attr-defined]


__all__ = ["reference_arrays", "reference_log"]
