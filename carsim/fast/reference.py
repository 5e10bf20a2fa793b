"""The built-in references as arrays for the compiled kernels (:func:`kernels.ref_sample`).

A built-in reference may be wrapped, to any depth, in the two rescalings
(:class:`carsim.sweep.timescale.TimeScaledReference`,
:class:`carsim.references.scaled.ScaledReference`): each layer is a row of the ``wrap``
array: the clock factor and the four factors its ``sample`` multiplies position and
derivatives by, as its ``rescaling()`` gives them (the numbers ``sample`` itself uses).
"""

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
from carsim.references.scaled import ScaledReference

#: Columns of a ``wrap`` row: clock factor, then the factors of position, velocity,
#: acceleration and jerk.
WRAP_COLUMNS = 5

#: The arrays of a reference for the kernels: ``(kind, params, breaks, coef, wrap)``.
ReferenceArrays = tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _base_arrays(r: object) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(kind, params, breaks, coef)`` of an unwrapped built-in reference (exact types)."""
    empty1, empty2 = np.zeros(1), np.zeros((1, 36))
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


#: The rescaling layers, by exact type: ``(module, qualified name)`` (carsim.sweep is a
#: layer above carsim.fast, which may not import it).
RESCALINGS = frozenset({("carsim.sweep.timescale", "TimeScaledReference"),
                        (ScaledReference.__module__, ScaledReference.__qualname__)})


def _wrap_row(r: object) -> tuple[object, list[float]] | None:
    """``(base, row)`` of a rescaling layer (exact types), ``None`` for anything else."""
    cls = type(r)
    if (cls.__module__, cls.__qualname__) not in RESCALINGS:
        return None
    base, clock, factors = r.rescaling()  # type: ignore[attr-defined]
    return base, [clock, *factors]


def reference_arrays(reference: object) -> ReferenceArrays | None:
    """``(kind, params, breaks, coef, wrap)`` of a reference for :func:`kernels.ref_sample`.

    ``wrap`` (n, :data:`WRAP_COLUMNS`) holds the rescaling layers around the built-in
    reference, outermost first (n = 0 for a bare one). ``None`` for any other reference
    (exact types only: a subclass may override ``sample``).
    """
    rows: list[list[float]] = []
    r = reference
    while (layer := _wrap_row(r)) is not None:
        r, row = layer
        rows.append(row)
    base = _base_arrays(r)
    if base is None:
        return None
    wrap = np.array(rows, dtype=float).reshape(len(rows), WRAP_COLUMNS)
    return (*base, wrap)


def reference_log(reference: object, t: np.ndarray) -> np.ndarray:
    """``reference.sample_array(t)`` (N, 4, 2), bit for bit, compiled where that is exact.

    The waypoint spline is arithmetic only (Horner), which numba evaluates with the same
    operations as numpy, so :func:`kernels.ref_log` gives the same bits at a fraction of the
    cost; the rescalings' ``sample_array`` multiply by the same factors as their ``sample``.
    The closed-form kinds call ``sin``/``cos``/``exp``, whose numpy versions may be
    vectorised implementations that differ from libm's in the last bit: they stay numpy.
    """
    arrays = reference_arrays(reference)
    if arrays is not None and arrays[0] == kernels.REF_WAYPOINTS:
        kind, rp, breaks, coef, wrap = arrays
        tt = np.asarray(t, dtype=float)
        if tt.ndim == 1:
            out = np.empty((tt.shape[0], 4, 2))
            if kernels.ref_log(kind, rp, breaks, coef, wrap, tt, out):
                return out
    return reference.sample_array(t)  # type: ignore[attr-defined]


__all__ = ["RESCALINGS", "WRAP_COLUMNS", "ReferenceArrays", "reference_arrays", "reference_log"]
