"""Desired trajectories of the rear-axle midpoint, with analytic derivatives up to 3rd order.

The tracking law of Prop. 4 needs the desired flat outputs ``(x_d(t), y_d(t))`` together with
their first three time derivatives. Every reference here gives them in closed form (or, for
the waypoint spline, from exact piecewise polynomials), never by numerical differentiation.

Two ways to evaluate a reference:

- :meth:`Reference.sample` -- one instant, plain Python floats and :mod:`math` only. This is
  the hot path of the closed loop.
- :meth:`Reference.sample_array` -- many instants at once with numpy, for plots and metrics.

Each formula is written once and evaluated by both (see :mod:`carsim.references.base`): the
two agree bit for bit for the polynomial references (lane change, waypoints), and within a
unit or so in the last place where numpy's vectorised ``exp`` (or ``sin``/``cos``) differs
from libm's.

Modules: :mod:`~carsim.references.base` (sample type, abstract reference, validation),
:mod:`~carsim.references.analytic` (parking, circle, figure eight, lane change, shuttle),
:mod:`~carsim.references.splines` (waypoint spline), :mod:`~carsim.references.registry`
(:data:`REFERENCES`, :func:`make_reference`).

Units are SI throughout: time [s], position [m], velocity [m/s], acceleration [m/s^2],
jerk [m/s^3], angles [rad], angular rates [rad/s].
"""

from carsim.references.analytic import (
    CircleReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    ShuttleReference,
)
from carsim.references.base import ClosedFormReference, Reference, RefSample
from carsim.references.registry import REFERENCES, make_reference
from carsim.references.splines import (
    END_CONDITIONS,
    MIN_WAYPOINTS,
    SPLINE_DEGREE,
    WaypointReference,
)

__all__ = [
    "END_CONDITIONS",
    "MIN_WAYPOINTS",
    "REFERENCES",
    "SPLINE_DEGREE",
    "CircleReference",
    "ClosedFormReference",
    "FigureEightReference",
    "LaneChangeReference",
    "ParkingReference",
    "RefSample",
    "Reference",
    "ShuttleReference",
    "WaypointReference",
    "make_reference",
]
