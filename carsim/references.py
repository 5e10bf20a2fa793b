"""Desired trajectories of the rear-axle midpoint, with analytic derivatives up to 3rd order.

The tracking law of Prop. 4 needs the desired flat outputs ``(x_d(t), y_d(t))`` together with
their first three time derivatives. Every reference here gives them in closed form (or, for
the waypoint spline, from exact piecewise polynomials), never by numerical differentiation.

Two ways to evaluate a reference:

- :meth:`Reference.sample` -- one instant, plain Python floats and :mod:`math` only. This is
  the hot path of the closed loop.
- :meth:`Reference.sample_array` -- many instants at once with numpy, for plots and metrics.
  It performs the same floating-point operations in the same order as :meth:`sample`, so the
  two agree to the last few bits (exactly for the polynomial references; within a unit or so
  in the last place where numpy's vectorised ``sin``/``cos``/``exp`` differ from libm's).

Units are SI throughout: time [s], position [m], velocity [m/s], acceleration [m/s^2],
jerk [m/s^3], angles [rad], angular rates [rad/s].
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from carsim.errors import ConfigurationError, check_finite

__all__ = [
    "REFERENCES",
    "CircleReference",
    "FigureEightReference",
    "LaneChangeReference",
    "ParkingReference",
    "RefSample",
    "Reference",
    "ShuttleReference",
    "WaypointReference",
    "make_reference",
]

_INF = math.inf


@dataclass(frozen=True, slots=True)
class RefSample:
    """The desired flat outputs and their first three derivatives at one instant.

    Attributes
    ----------
    t : float
        Time [s].
    x, y : float
        Desired position of the rear-axle midpoint [m].
    vx, vy : float
        Velocity [m/s].
    ax, ay : float
        Acceleration [m/s^2].
    jx, jy : float
        Jerk (third derivative of position) [m/s^3].
    """

    t: float
    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float
    jx: float
    jy: float


class Reference(ABC):
    """A desired trajectory ``t -> (x_d, y_d)`` with analytic derivatives up to 3rd order.

    Subclasses are frozen dataclasses whose parameters are validated at construction.

    Attributes
    ----------
    name : str
        Registry key of the reference kind (see :data:`REFERENCES`).
    """

    __slots__ = ()

    name: ClassVar[str]

    @abstractmethod
    def sample(self, t: float) -> RefSample:
        """Position and its first three derivatives at time ``t`` [s].

        Plain floats only; cheap enough to be called at every control step.
        """

    def sample_array(self, t: Any) -> np.ndarray:
        """Position and derivatives at many times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s] (a scalar is treated as N = 1).

        Returns
        -------
        numpy.ndarray, shape (N, 4, 2)
            ``out[i, k, j]``: ``k``-th time derivative (0 = position [m], 1 = velocity [m/s],
            2 = acceleration [m/s^2], 3 = jerk [m/s^3]) of coordinate ``j`` (0 = x, 1 = y)
            at ``t[i]``.
        """
        try:
            tt = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"{type(self).__name__}.sample_array: t must be an array of real times, got {t!r}"
            ) from exc
        if tt.ndim == 0:
            tt = tt.reshape(1)
        if tt.ndim != 1:
            raise ConfigurationError(
                f"{type(self).__name__}.sample_array: t must be 1-D (shape (N,)), got shape"
                f" {tt.shape}"
            )
        return self._sample_array(tt)

    @abstractmethod
    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        """Vectorised body of :meth:`sample_array`: ``t`` is 1-D float, returns (N, 4, 2)."""

    @property
    def goal(self) -> tuple[float, float] | None:
        """Point ``(x, y)`` [m] the reference comes to rest at, or ``None`` if it never does."""
        return None

    @property
    def t_range(self) -> tuple[float, float]:
        """Interval ``(t_min, t_max)`` [s] on which the reference is defined."""
        return (-_INF, _INF)

    @abstractmethod
    def describe(self) -> str:
        """One line naming the reference and its parameters (with units)."""

    @classmethod
    @abstractmethod
    def example(cls) -> Reference:
        """A representative instance (the paper's parameters where the paper has them)."""


# --------------------------------------------------------------------------- validation


def _coerce_finite(obj: object, *names: str) -> None:
    """Check that the named fields of a frozen dataclass are finite reals; store as float."""
    owner = type(obj).__name__
    check_finite(owner, **{n: getattr(obj, n) for n in names})
    for n in names:
        object.__setattr__(obj, n, float(getattr(obj, n)))


def _require_positive(obj: object, name: str, unit: str) -> None:
    value = getattr(obj, name)
    if not value > 0.0:
        raise ConfigurationError(
            f"{type(obj).__name__}: {name} = {value!r} {unit} must be > 0"
        )


def _require_nonzero(obj: object, name: str, unit: str, hint: str) -> None:
    value = getattr(obj, name)
    if value == 0.0:
        raise ConfigurationError(
            f"{type(obj).__name__}: {name} = {value!r} {unit} must be nonzero ({hint})"
        )


def _empty(t: np.ndarray) -> np.ndarray:
    return np.empty((t.shape[0], 4, 2), dtype=float)


# --------------------------------------------------------------------------- 1. parking


@dataclass(frozen=True, slots=True)
class ParkingReference(Reference):
    """Point-to-point path of the paper's Simulation 4.1 (parking, Fig. 2).

    ``x_d = A1 exp(-r1 t) + x_goal`` with ``A1 = x0 - x_goal``, and likewise
    ``y_d = A2 exp(-r2 t) + y_goal`` with ``A2 = y0 - y_goal``. It starts at ``(x0, y0)`` at
    ``t = 0`` and converges exponentially to the goal, where the desired speed vanishes
    (hence the controller's ``u1 -> 0`` singularity, Remark 1 of the paper). Defined for every
    ``t``; meaningful for ``t >= 0``.

    Parameters
    ----------
    x0, y0 : float
        Start position at ``t = 0`` [m]; the paper uses (1, 10).
    x_goal, y_goal : float
        Parking spot ``(x(inf), y(inf))`` [m]; the paper uses (0, 0).
    r1, r2 : float
        Convergence rates in x and y [1/s], both > 0; the paper uses 0.15 and 0.20.
    """

    name: ClassVar[str] = "parking"

    x0: float
    y0: float
    x_goal: float = 0.0
    y_goal: float = 0.0
    r1: float = 0.15
    r2: float = 0.20

    def __post_init__(self) -> None:
        _coerce_finite(self, "x0", "y0", "x_goal", "y_goal", "r1", "r2")
        _require_positive(self, "r1", "1/s")
        _require_positive(self, "r2", "1/s")

    @classmethod
    def example(cls) -> ParkingReference:
        """The paper's Simulation 4.1: from (1, 10) to (0, 0), r1 = 0.15, r2 = 0.20."""
        return cls(x0=1.0, y0=10.0)

    def sample(self, t: float) -> RefSample:
        r1, r2 = self.r1, self.r2
        ex = math.exp(-r1 * t)
        ey = math.exp(-r2 * t)
        kx = (self.x0 - self.x_goal) * ex
        ky = (self.y0 - self.y_goal) * ey
        # x0*e + xg*(1 - e) == A1*e + xg, written so that t = 0 gives x0 exactly.
        return RefSample(
            t,
            self.x0 * ex + self.x_goal * (1.0 - ex),
            self.y0 * ey + self.y_goal * (1.0 - ey),
            -r1 * kx, -r2 * ky,
            r1 * r1 * kx, r2 * r2 * ky,
            -r1 * r1 * r1 * kx, -r2 * r2 * r2 * ky,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        out = _empty(t)
        for j, (p0, pg, r) in enumerate(((self.x0, self.x_goal, self.r1),
                                         (self.y0, self.y_goal, self.r2))):
            e = np.exp(-r * t)
            k = (p0 - pg) * e
            out[:, 0, j] = p0 * e + pg * (1.0 - e)
            out[:, 1, j] = -r * k
            out[:, 2, j] = r * r * k
            out[:, 3, j] = -r * r * r * k
        return out

    @property
    def goal(self) -> tuple[float, float]:
        """The parking spot ``(x_goal, y_goal)`` [m], reached as ``t -> inf``."""
        return (self.x_goal, self.y_goal)

    def describe(self) -> str:
        return (
            f"parking: exponential approach from ({self.x0:g}, {self.y0:g}) m to"
            f" ({self.x_goal:g}, {self.y_goal:g}) m, r1 = {self.r1:g} 1/s, r2 = {self.r2:g} 1/s"
        )


# --------------------------------------------------------------------------- 2. circle


@dataclass(frozen=True, slots=True)
class CircleReference(Reference):
    """Circle of the paper's Simulation 4.2 (Fig. 3), traversed at constant speed ``R |omega|``.

    ``x_d = cx + R cos(omega t + phase)``, ``y_d = cy + R sin(omega t + phase)``.

    Parameters
    ----------
    R : float
        Radius [m], > 0; the paper uses 15.
    omega : float
        Angular rate [rad/s], nonzero; positive is counter-clockwise, negative clockwise. The
        paper uses 0.017 (speed 0.255 m/s, one lap in about 370 s).
    cx, cy : float
        Centre [m].
    phase : float
        Polar angle of the desired point at ``t = 0`` [rad].
    """

    name: ClassVar[str] = "circle"

    R: float = 15.0
    omega: float = 0.017
    cx: float = 0.0
    cy: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        _coerce_finite(self, "R", "omega", "cx", "cy", "phase")
        _require_positive(self, "R", "m")
        _require_nonzero(self, "omega", "rad/s",
                         "positive = counter-clockwise, negative = clockwise")

    @classmethod
    def example(cls) -> CircleReference:
        """The paper's Simulation 4.2: R = 15 m, omega = 0.017 rad/s about the origin."""
        return cls()

    @property
    def speed(self) -> float:
        """Constant desired speed ``R |omega|`` [m/s]."""
        return self.R * abs(self.omega)

    def sample(self, t: float) -> RefSample:
        R, w = self.R, self.omega
        th = w * t + self.phase
        c = math.cos(th)
        s = math.sin(th)
        Rw = R * w
        Rw2 = Rw * w
        Rw3 = Rw2 * w
        return RefSample(
            t,
            self.cx + R * c, self.cy + R * s,
            -Rw * s, Rw * c,
            -Rw2 * c, -Rw2 * s,
            Rw3 * s, -Rw3 * c,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        R, w = self.R, self.omega
        th = w * t + self.phase
        c = np.cos(th)
        s = np.sin(th)
        Rw = R * w
        Rw2 = Rw * w
        Rw3 = Rw2 * w
        out = _empty(t)
        out[:, 0, 0] = self.cx + R * c
        out[:, 0, 1] = self.cy + R * s
        out[:, 1, 0] = -Rw * s
        out[:, 1, 1] = Rw * c
        out[:, 2, 0] = -Rw2 * c
        out[:, 2, 1] = -Rw2 * s
        out[:, 3, 0] = Rw3 * s
        out[:, 3, 1] = -Rw3 * c
        return out

    def describe(self) -> str:
        sense = "counter-clockwise" if self.omega > 0 else "clockwise"
        return (
            f"circle: R = {self.R:g} m about ({self.cx:g}, {self.cy:g}) m, omega = {self.omega:g}"
            f" rad/s ({sense}, speed {self.speed:g} m/s), phase = {self.phase:g} rad"
        )


# --------------------------------------------------------------------------- 3. figure eight


@dataclass(frozen=True, slots=True)
class FigureEightReference(Reference):
    """Lemniscate of Gerono, a figure eight lying along the x axis.

    With ``phi = omega t``::

        x_d = cx + a sin(phi)
        y_d = cy + (a / 2) sin(2 phi)        (= a sin(phi) cos(phi))

    It starts at the crossing point ``(cx, cy)`` moving along ``sign(omega) (1, 1)``, spans
    ``[cx - a, cx + a]`` by ``[cy - a/2, cy + a/2]``, and repeats every ``2 pi / |omega|``.

    The speed never vanishes: ``|v|^2 = a^2 omega^2 (cos^2 phi + cos^2 2phi)``, and with
    ``c = cos^2 phi`` that is ``a^2 omega^2 (4c^2 - 3c + 1) >= a^2 omega^2 * 7/16``, so
    ``a |omega| sqrt(7) / 4 <= |v| <= a |omega| sqrt(2)`` (see :meth:`speed_bounds`).
    The curvature is largest, ``1/a`` [1/m], at the two far ends ``x = cx +- a``.

    Parameters
    ----------
    a : float
        Half-length of the eight along x [m], > 0.
    omega : float
        Angular rate of the parameter [rad/s], nonzero (the sign sets the direction).
    cx, cy : float
        Centre (the crossing point) [m].
    """

    name: ClassVar[str] = "figure_eight"

    a: float
    omega: float
    cx: float = 0.0
    cy: float = 0.0

    def __post_init__(self) -> None:
        _coerce_finite(self, "a", "omega", "cx", "cy")
        _require_positive(self, "a", "m")
        _require_nonzero(self, "omega", "rad/s", "its sign sets the direction of travel")

    @classmethod
    def example(cls) -> FigureEightReference:
        """An eight 30 m by 7.5 m, speed between 0.1 and 0.25 m/s (paper-like speeds)."""
        return cls(a=15.0, omega=0.012)

    def speed_bounds(self) -> tuple[float, float]:
        """Minimum and maximum desired speed ``(a|w| sqrt(7)/4, a|w| sqrt(2))`` [m/s]."""
        aw = self.a * abs(self.omega)
        return (aw * math.sqrt(7.0) / 4.0, aw * math.sqrt(2.0))

    def sample(self, t: float) -> RefSample:
        a, w = self.a, self.omega
        phi = w * t
        s1 = math.sin(phi)
        c1 = math.cos(phi)
        s2 = math.sin(2.0 * phi)
        c2 = math.cos(2.0 * phi)
        aw = a * w
        aw2 = aw * w
        aw3 = aw2 * w
        return RefSample(
            t,
            self.cx + a * s1, self.cy + 0.5 * a * s2,
            aw * c1, aw * c2,
            -aw2 * s1, -2.0 * aw2 * s2,
            -aw3 * c1, -4.0 * aw3 * c2,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        a, w = self.a, self.omega
        phi = w * t
        s1 = np.sin(phi)
        c1 = np.cos(phi)
        s2 = np.sin(2.0 * phi)
        c2 = np.cos(2.0 * phi)
        aw = a * w
        aw2 = aw * w
        aw3 = aw2 * w
        out = _empty(t)
        out[:, 0, 0] = self.cx + a * s1
        out[:, 0, 1] = self.cy + 0.5 * a * s2
        out[:, 1, 0] = aw * c1
        out[:, 1, 1] = aw * c2
        out[:, 2, 0] = -aw2 * s1
        out[:, 2, 1] = -2.0 * aw2 * s2
        out[:, 3, 0] = -aw3 * c1
        out[:, 3, 1] = -4.0 * aw3 * c2
        return out

    def describe(self) -> str:
        lo, hi = self.speed_bounds()
        return (
            f"figure_eight: lemniscate of Gerono, a = {self.a:g} m, omega = {self.omega:g} rad/s,"
            f" centre ({self.cx:g}, {self.cy:g}) m, speed in [{lo:.3g}, {hi:.3g}] m/s"
        )


# --------------------------------------------------------------------------- 4. lane change


def _smoothstep7(u: float) -> tuple[float, float, float, float]:
    """Septic smoothstep ``s(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7`` and ``s', s'', s'''``.

    ``u`` is clamped to [0, 1]; ``s(0) = 0``, ``s(1) = 1``, and ``s', s'', s'''`` vanish at
    both ends, so the step extended by constants is C3.
    """
    if u <= 0.0:
        u = 0.0
    elif u >= 1.0:
        u = 1.0
    v = 1.0 - u
    uv = u * v
    return (
        u * u * u * u * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))),
        140.0 * uv * uv * uv,
        420.0 * uv * uv * (1.0 - 2.0 * u),
        840.0 * uv * (5.0 * u * u - 5.0 * u + 1.0),
    )


@dataclass(frozen=True, slots=True)
class LaneChangeReference(Reference):
    """Straight line along x at constant speed with one smooth lateral shift (lane change).

    ``x_d = x0 + speed t`` and ``y_d = y0 + offset s(u)``, ``u = (t - t_change)/duration + 1/2``,
    where ``s`` is the septic smoothstep ``35u^4 - 84u^5 + 70u^6 - 20u^7`` on [0, 1] (0 before,
    1 after). The shift starts exactly at ``t_change - duration/2`` and ends exactly at
    ``t_change + duration/2``; position and its first three derivatives are continuous
    everywhere (C3, which is all the tracking law needs; the 4th derivative jumps at the two
    ends). The peak lateral speed is ``(35/16) offset / duration`` at ``t_change``.

    Parameters
    ----------
    speed : float
        Longitudinal velocity [m/s], nonzero; negative drives towards -x.
    offset : float
        Lateral displacement [m] (positive = to +y); 0 gives a plain straight line.
    t_change : float
        Centre of the manoeuvre [s].
    duration : float
        Length of the manoeuvre [s], > 0.
    x0, y0 : float
        Position at ``t = 0`` [m] (``y0`` is the lane before the change).
    """

    name: ClassVar[str] = "lane_change"

    speed: float
    offset: float
    t_change: float
    duration: float
    x0: float = 0.0
    y0: float = 0.0

    def __post_init__(self) -> None:
        _coerce_finite(self, "speed", "offset", "t_change", "duration", "x0", "y0")
        _require_nonzero(self, "speed", "m/s", "negative drives towards -x")
        _require_positive(self, "duration", "s")

    @classmethod
    def example(cls) -> LaneChangeReference:
        """0.5 m/s along x, a 3 m shift to the left centred at t = 30 s, lasting 12 s."""
        return cls(speed=0.5, offset=3.0, t_change=30.0, duration=12.0)

    def sample(self, t: float) -> RefSample:
        D = self.duration
        s0, s1, s2, s3 = _smoothstep7((t - self.t_change) / D + 0.5)
        k1 = self.offset / D
        k2 = k1 / D
        k3 = k2 / D
        return RefSample(
            t,
            self.x0 + self.speed * t, self.y0 + self.offset * s0,
            self.speed, k1 * s1,
            0.0, k2 * s2,
            0.0, k3 * s3,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        D = self.duration
        u = np.clip((t - self.t_change) / D + 0.5, 0.0, 1.0)
        v = 1.0 - u
        uv = u * v
        k1 = self.offset / D
        k2 = k1 / D
        k3 = k2 / D
        out = np.zeros((t.shape[0], 4, 2), dtype=float)
        out[:, 0, 0] = self.x0 + self.speed * t
        out[:, 1, 0] = self.speed
        out[:, 0, 1] = self.y0 + self.offset * (
            u * u * u * u * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))))
        out[:, 1, 1] = k1 * (140.0 * uv * uv * uv)
        out[:, 2, 1] = k2 * (420.0 * uv * uv * (1.0 - 2.0 * u))
        out[:, 3, 1] = k3 * (840.0 * uv * (5.0 * u * u - 5.0 * u + 1.0))
        return out

    def describe(self) -> str:
        return (
            f"lane_change: {self.speed:g} m/s along x from ({self.x0:g}, {self.y0:g}) m, lateral"
            f" shift {self.offset:g} m centred at t = {self.t_change:g} s over {self.duration:g} s"
        )


# --------------------------------------------------------------------------- 5. waypoints

#: Degree of the waypoint spline: quintic, C4 across knots, so the jerk is continuous.
SPLINE_DEGREE = 5
#: Fewest waypoints accepted: k + 1 for a degree-k spline.
MIN_WAYPOINTS = SPLINE_DEGREE + 1
#: End conditions of the quintic spline, two per end: derivative orders set to zero.
END_CONDITIONS: dict[str, list[tuple[int, float]]] = {
    "clamped": [(1, 0.0), (2, 0.0)],  # at rest: velocity and acceleration zero
    "natural": [(3, 0.0), (4, 0.0)],  # moving: jerk and snap zero
}


def _as_waypoints(owner: str, points: Any) -> np.ndarray:
    """Validate waypoints: finite reals of shape (N, 2) with N >= MIN_WAYPOINTS."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"{owner}: points must be an (N, 2) array of real numbers [m], got {points!r}"
        ) from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise ConfigurationError(f"{owner}: points must have shape (N, 2), got {p.shape}")
    if p.shape[0] < MIN_WAYPOINTS:
        raise ConfigurationError(
            f"{owner}: got {p.shape[0]} points, but a quintic (k = {SPLINE_DEGREE}) spline"
            f" needs at least {MIN_WAYPOINTS} points"
        )
    if not np.all(np.isfinite(p)):
        bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
        raise ConfigurationError(
            f"{owner}: points must be finite, got non-finite points at indices {bad.tolist()}"
        )
    return p


def _horner_coefficients(c: np.ndarray) -> np.ndarray:
    """Per-interval Horner coefficients of a quintic and its first three derivatives.

    Parameters
    ----------
    c : numpy.ndarray, shape (6, m)
        Local power-basis coefficients, highest power first (``PPoly.c`` layout).

    Returns
    -------
    numpy.ndarray, shape (m, 18)
        Columns ``[c5 c4 c3 c2 c1 c0 | 5c5 4c4 3c3 2c2 c1 | 20c5 12c4 6c3 2c2 | 60c5 24c4 6c3]``
        (index ``p`` stands for the coefficient of ``s^p``).
    """
    a, b, cc, d, e, f = c
    return np.stack([
        a, b, cc, d, e, f,
        5.0 * a, 4.0 * b, 3.0 * cc, 2.0 * d, e,
        20.0 * a, 12.0 * b, 6.0 * cc, 2.0 * d,
        60.0 * a, 24.0 * b, 6.0 * cc,
    ], axis=1)


@dataclass(frozen=True, slots=True)
class WaypointReference(Reference):
    """Quintic interpolating spline through timed waypoints.

    The spline (``scipy.interpolate.make_interp_spline``, ``k = 5``) passes through
    ``points[i]`` at ``times[i]`` and is C4 on ``[times[0], times[-1]]``, so position,
    velocity, acceleration and jerk are all continuous across the waypoints. Each coordinate is
    converted once to local polynomials per interval; :meth:`sample` then finds the interval by
    bisection and evaluates with Horner's rule on floats.

    End conditions, two per end (``start`` and ``end``):

    - ``"clamped"``: velocity and acceleration zero -- the reference is at rest there;
    - ``"natural"``: jerk and snap (3rd and 4th derivatives) zero -- it moves through.

    The default is ``start="natural"``, ``end="clamped"``: like the paper's parking path, the
    reference is already moving at the start (so the controller's ``u1 = 0`` singularity is not
    demanded at ``t = 0``) and comes to rest at the last waypoint. :attr:`goal` is the last
    waypoint when ``end == "clamped"`` and ``None`` otherwise.

    Parameters
    ----------
    times : array_like, shape (N,)
        Strictly increasing finite times [s], ``N >= 6``.
    points : array_like, shape (N, 2)
        Finite waypoints ``(x, y)`` [m].
    start, end : {"natural", "clamped"}
        End conditions at ``times[0]`` and ``times[-1]``.

    Notes
    -----
    ``times`` and ``points`` are stored as tuples of floats (the instance is hashable).
    :meth:`sample` outside :attr:`t_range` raises :class:`ConfigurationError`.
    """

    name: ClassVar[str] = "waypoints"

    times: tuple[float, ...]
    points: tuple[tuple[float, float], ...]
    start: str = "natural"
    end: str = "clamped"
    _breaks: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _coef: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)
    _coef_array: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        try:
            t = np.asarray(self.times, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"{owner}: times must be a 1-D array of real numbers [s], got {self.times!r}"
            ) from exc
        if t.ndim != 1:
            raise ConfigurationError(f"{owner}: times must be 1-D, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            bad = np.flatnonzero(~np.isfinite(t))
            raise ConfigurationError(
                f"{owner}: times must be finite, got non-finite times at indices {bad.tolist()}"
            )
        p = _as_waypoints(owner, self.points)
        if t.shape[0] != p.shape[0]:
            raise ConfigurationError(
                f"{owner}: times has {t.shape[0]} entries but points has {p.shape[0]} rows;"
                " there must be one time per waypoint"
            )
        steps = np.diff(t)
        if not np.all(steps > 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0])
            raise ConfigurationError(
                f"{owner}: times must be strictly increasing, but times[{i}] ="
                f" {float(t[i])!r} s and times[{i + 1}] = {float(t[i + 1])!r} s"
            )
        for which in ("start", "end"):
            value = getattr(self, which)
            if value not in END_CONDITIONS:
                raise ConfigurationError(
                    f"{owner}: {which} = {value!r} is not an end condition; allowed:"
                    f" {', '.join(repr(k) for k in END_CONDITIONS)}"
                )

        # scipy is imported here only: it costs most of carsim's import time.
        from scipy.interpolate import BSpline, PPoly, make_interp_spline

        spline = make_interp_spline(
            t, p, k=SPLINE_DEGREE, bc_type=(END_CONDITIONS[self.start], END_CONDITIONS[self.end])
        )
        ppx = PPoly.from_spline(BSpline(spline.t, spline.c[:, 0], SPLINE_DEGREE))
        ppy = PPoly.from_spline(BSpline(spline.t, spline.c[:, 1], SPLINE_DEGREE))
        # from_spline keeps the zero-length intervals of repeated boundary knots: drop them.
        keep = np.flatnonzero(np.diff(ppx.x) > 0.0)
        breaks = ppx.x[np.r_[keep, keep[-1] + 1]]
        coef = np.hstack([_horner_coefficients(ppx.c[:, keep]),
                          _horner_coefficients(ppy.c[:, keep])])
        coef.setflags(write=False)

        object.__setattr__(self, "times", tuple(float(v) for v in t))
        object.__setattr__(self, "points", tuple((float(x), float(y)) for x, y in p))
        object.__setattr__(self, "_breaks", tuple(float(v) for v in breaks))
        object.__setattr__(self, "_coef", tuple(tuple(float(v) for v in row) for row in coef))
        object.__setattr__(self, "_coef_array", coef)

    @classmethod
    def from_waypoints(cls, points: Any, speed: float, start: str = "natural",
                       end: str = "clamped", t0: float = 0.0) -> WaypointReference:
        """Time the waypoints by chord length: ``times[i+1] - times[i] = |p[i+1] - p[i]| / speed``.

        Parameters
        ----------
        points : array_like, shape (N, 2)
            Waypoints [m], N >= 6, no two consecutive ones equal.
        speed : float
            Mean speed along the polygon [m/s], > 0. With clamped ends the spline starts or
            stops at rest, so it runs faster than ``speed`` in between.
        start, end : {"natural", "clamped"}
            End conditions, as in the class.
        t0 : float
            Time of the first waypoint [s].
        """
        check_finite(f"{cls.__name__}.from_waypoints", speed=speed, t0=t0)
        if not float(speed) > 0.0:
            raise ConfigurationError(
                f"{cls.__name__}.from_waypoints: speed = {speed!r} m/s must be > 0"
            )
        p = _as_waypoints(f"{cls.__name__}.from_waypoints", points)
        chord = np.hypot(*np.diff(p, axis=0).T)
        if not np.all(chord > 0.0):
            i = int(np.flatnonzero(~(chord > 0.0))[0])
            raise ConfigurationError(
                f"{cls.__name__}.from_waypoints: points[{i}] and points[{i + 1}] are both"
                f" {p[i].tolist()}; consecutive points must differ to be timed by chord length"
            )
        times = float(t0) + np.concatenate([[0.0], np.cumsum(chord)]) / float(speed)
        return cls(times=times, points=p, start=start, end=end)

    @classmethod
    def example(cls) -> WaypointReference:
        """An S-shaped course through 8 waypoints at 0.4 m/s, coming to rest at the last."""
        pts = [(0.0, 0.0), (4.0, 1.0), (8.0, 4.0), (12.0, 5.0), (16.0, 4.0),
               (20.0, 1.0), (24.0, 0.0), (28.0, 0.5)]
        return cls.from_waypoints(pts, speed=0.4)

    @property
    def t_range(self) -> tuple[float, float]:
        """``(times[0], times[-1])`` [s]."""
        return (self.times[0], self.times[-1])

    @property
    def goal(self) -> tuple[float, float] | None:
        """The last waypoint if ``end == "clamped"`` (at rest there), else ``None``."""
        return self.points[-1] if self.end == "clamped" else None

    def _out_of_range(self, t: Any) -> ConfigurationError:
        t0, t1 = self.t_range
        return ConfigurationError(
            f"{type(self).__name__}: t = {t!r} s is outside the range [{t0:g}, {t1:g}] s"
            " on which the waypoint spline is defined"
        )

    def sample(self, t: float) -> RefSample:
        br = self._breaks
        if not br[0] <= t <= br[-1]:
            raise self._out_of_range(t)
        i = bisect_right(br, t) - 1
        if i == len(br) - 1:
            i -= 1
        s = t - br[i]
        (a, b, c, d, e, f, a1, b1, c1, d1, e1, a2, b2, c2, d2, a3, b3, c3,
         A, B, C, D, E, F, A1, B1, C1, D1, E1, A2, B2, C2, D2, A3, B3, C3) = self._coef[i]
        return RefSample(
            t,
            ((((a * s + b) * s + c) * s + d) * s + e) * s + f,
            ((((A * s + B) * s + C) * s + D) * s + E) * s + F,
            (((a1 * s + b1) * s + c1) * s + d1) * s + e1,
            (((A1 * s + B1) * s + C1) * s + D1) * s + E1,
            ((a2 * s + b2) * s + c2) * s + d2,
            ((A2 * s + B2) * s + C2) * s + D2,
            (a3 * s + b3) * s + c3,
            (A3 * s + B3) * s + C3,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        br = np.asarray(self._breaks)
        inside = (t >= br[0]) & (t <= br[-1])
        if not np.all(inside):
            raise self._out_of_range(t[~inside][0].item())
        i = np.clip(np.searchsorted(br, t, side="right") - 1, 0, br.shape[0] - 2)
        s = t - br[i]
        k = self._coef_array[i]
        out = _empty(t)
        for j, o in ((0, 0), (1, 18)):
            out[:, 0, j] = ((((k[:, o] * s + k[:, o + 1]) * s + k[:, o + 2]) * s + k[:, o + 3])
                            * s + k[:, o + 4]) * s + k[:, o + 5]
            out[:, 1, j] = (((k[:, o + 6] * s + k[:, o + 7]) * s + k[:, o + 8]) * s
                            + k[:, o + 9]) * s + k[:, o + 10]
            out[:, 2, j] = ((k[:, o + 11] * s + k[:, o + 12]) * s + k[:, o + 13]) * s + k[:, o + 14]
            out[:, 3, j] = (k[:, o + 15] * s + k[:, o + 16]) * s + k[:, o + 17]
        return out

    def describe(self) -> str:
        t0, t1 = self.t_range
        x, y = self.points[-1]
        return (
            f"waypoints: quintic spline through {len(self.times)} points over t in"
            f" [{t0:g}, {t1:g}] s, ending at ({x:g}, {y:g}) m, start={self.start},"
            f" end={self.end}"
        )


# --------------------------------------------------------------------------- 6. shuttle


@dataclass(frozen=True, slots=True)
class ShuttleReference(Reference):
    """Forward-and-reverse shuttle along a straight line: a reverse manoeuvre with cusps.

    ``p_d(t) = (x0, y0) + amplitude sin(omega t) (cos heading, sin heading)``.

    The car starts at ``(x0, y0)`` driving forward along ``heading`` at the peak speed
    ``amplitude omega``, slows down, stops at ``x0 + amplitude`` and backs up past the start to
    the other end, and so on. The signed speed along ``heading``,
    ``amplitude omega cos(omega t)``, passes smoothly through zero and changes sign at
    ``t_k = (pi/2 + k pi) / omega`` (:meth:`zero_speed_times`), where the acceleration
    ``-+amplitude omega^2`` is nonzero: the controller's ``u1 = 0`` singularity is crossed
    transversally. The path is straight on purpose: at a cusp the curvature
    ``|v x a| / |v|^3`` stays bounded only if acceleration and jerk are parallel there, which a
    straight line guarantees, so the required steering angle stays zero and within any limit.

    Parameters
    ----------
    amplitude : float
        Distance from the centre to either turning point [m], > 0.
    omega : float
        Angular frequency [rad/s], > 0; the period is ``2 pi / omega``.
    x0, y0 : float
        Centre of the stroke, and the position at ``t = 0`` [m].
    heading : float
        Direction of the initial forward motion from the world x axis [rad].
    """

    name: ClassVar[str] = "shuttle"

    amplitude: float = 5.0
    omega: float = 0.05
    x0: float = 0.0
    y0: float = 0.0
    heading: float = 0.0
    _ux: float = field(init=False, repr=False, compare=False)
    _uy: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _coerce_finite(self, "amplitude", "omega", "x0", "y0", "heading")
        _require_positive(self, "amplitude", "m")
        if not self.omega > 0.0:
            raise ConfigurationError(
                f"{type(self).__name__}: omega = {self.omega!r} rad/s must be > 0"
                " (use heading to reverse the direction)"
            )
        object.__setattr__(self, "_ux", math.cos(self.heading))
        object.__setattr__(self, "_uy", math.sin(self.heading))

    @classmethod
    def example(cls) -> ShuttleReference:
        """A 5 m stroke each side at up to 0.25 m/s; first stop at t = 10 pi (about 31.4 s)."""
        return cls()

    def signed_speed(self, t: float) -> float:
        """Velocity along ``heading``, ``amplitude omega cos(omega t)`` [m/s]: < 0 reversing."""
        return self.amplitude * self.omega * math.cos(self.omega * t)

    def zero_speed_times(self, t_min: float = 0.0, t_max: float | None = None) -> list[float]:
        """Instants in ``[t_min, t_max]`` [s] where the speed is zero and changes sign.

        These are ``t_k = (pi/2 + k pi) / omega`` for integer ``k``: even ``k`` at the far end
        (``x0 + amplitude``, forward -> reverse), odd ``k`` at the near end (reverse ->
        forward). ``t_max`` defaults to ``t_min`` plus one period ``2 pi / omega``.
        """
        if t_max is None:
            t_max = t_min + 2.0 * math.pi / self.omega
        check_finite(f"{type(self).__name__}.zero_speed_times", t_min=t_min, t_max=t_max)
        if t_max < t_min:
            raise ConfigurationError(
                f"{type(self).__name__}.zero_speed_times: t_max = {t_max!r} s must be >="
                f" t_min = {t_min!r} s"
            )
        w = self.omega
        k_lo = math.ceil((w * t_min - 0.5 * math.pi) / math.pi)
        k_hi = math.floor((w * t_max - 0.5 * math.pi) / math.pi)
        times = [(0.5 * math.pi + k * math.pi) / w for k in range(k_lo, k_hi + 1)]
        return [tk for tk in times if t_min <= tk <= t_max]

    def sample(self, t: float) -> RefSample:
        w = self.omega
        Aw = self.amplitude * w
        Aw2 = Aw * w
        Aw3 = Aw2 * w
        s = math.sin(w * t)
        c = math.cos(w * t)
        ux, uy = self._ux, self._uy
        q0 = self.amplitude * s
        q1 = Aw * c
        q2 = -Aw2 * s
        q3 = -Aw3 * c
        return RefSample(
            t,
            self.x0 + q0 * ux, self.y0 + q0 * uy,
            q1 * ux, q1 * uy,
            q2 * ux, q2 * uy,
            q3 * ux, q3 * uy,
        )

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        w = self.omega
        Aw = self.amplitude * w
        Aw2 = Aw * w
        Aw3 = Aw2 * w
        s = np.sin(w * t)
        c = np.cos(w * t)
        q = (self.amplitude * s, Aw * c, -Aw2 * s, -Aw3 * c)
        out = _empty(t)
        for k in range(4):
            out[:, k, 0] = q[k] * self._ux
            out[:, k, 1] = q[k] * self._uy
        out[:, 0, 0] += self.x0
        out[:, 0, 1] += self.y0
        return out

    def describe(self) -> str:
        return (
            f"shuttle: forward/reverse along heading {self.heading:g} rad about"
            f" ({self.x0:g}, {self.y0:g}) m, amplitude {self.amplitude:g} m, omega ="
            f" {self.omega:g} rad/s, speed zero at t = (pi/2 + k pi)/{self.omega:g} s"
        )


# --------------------------------------------------------------------------- registry

#: Reference kinds by name.
REFERENCES: dict[str, type[Reference]] = {
    cls.name: cls
    for cls in (ParkingReference, CircleReference, FigureEightReference, LaneChangeReference,
                WaypointReference, ShuttleReference)
}


def _check_keywords(what: str, params: dict[str, Any], allowed: list[str],
                    required: list[str]) -> None:
    unknown = [k for k in params if k not in allowed]
    missing = [k for k in required if k not in params]
    problems = []
    if unknown:
        problems.append(f"unknown parameter(s) {', '.join(unknown)}")
    if missing:
        problems.append(f"missing required parameter(s) {', '.join(missing)}")
    if problems:
        raise ConfigurationError(
            f"{what}: {'; '.join(problems)}. Accepted parameters: {', '.join(allowed)}"
            f" (required: {', '.join(required) or 'none'})"
        )


def make_reference(kind: str, **params: Any) -> Reference:
    """Build a reference by registry name.

    Parameters
    ----------
    kind : str
        One of the keys of :data:`REFERENCES`.
    **params
        Constructor parameters of that class. For ``"waypoints"`` either
        ``times, points[, start, end]`` or, when ``speed`` is given,
        ``points, speed[, start, end, t0]`` (see :meth:`WaypointReference.from_waypoints`).

    Raises
    ------
    ConfigurationError
        On an unknown kind (the message lists the known ones), on unknown or missing
        parameters (named in the message), or on invalid parameter values.
    """
    try:
        cls = REFERENCES[kind]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown reference kind {kind!r}; known kinds: {', '.join(REFERENCES)}"
        ) from None
    if cls is WaypointReference and "speed" in params:
        _check_keywords(f"reference {kind!r} (timed by speed)", params,
                        ["points", "speed", "start", "end", "t0"], ["points", "speed"])
        return WaypointReference.from_waypoints(**params)
    init = [f for f in fields(cls) if f.init]
    required = [f.name for f in init if f.default is MISSING and f.default_factory is MISSING]
    _check_keywords(f"reference {kind!r}", params, [f.name for f in init], required)
    return cls(**params)
