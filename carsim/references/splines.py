"""The waypoint reference: a quintic interpolating spline through timed waypoints.

The spline is converted once to local polynomials per interval; both evaluation paths find the
interval (bisection on floats, ``searchsorted`` on arrays) and then evaluate the same Horner
scheme, :func:`horner`, so that ``sample`` and ``sample_array`` agree bit for bit.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from carsim.errors import ConfigurationError, check_finite
from carsim.references.base import ARRAY, SCALAR, Evaluator, Out, Real, Reference, RefSample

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


def horner(k: Sequence[Real], s: Real, t: Real, ev: Evaluator[Real, Out]) -> Out:
    """Position and derivatives of both coordinates from one interval's coefficients.

    Parameters
    ----------
    k : sequence of 36 floats, or of 36 arrays of shape (N,)
        Row of :attr:`WaypointReference._coef`: the 18 columns of
        :func:`_horner_coefficients` for x, then the 18 for y.
    s : float or numpy.ndarray, shape (N,)
        Time since the start of the interval [s].
    t : float or numpy.ndarray, shape (N,)
        Time [s], passed on to ``ev.pack``.
    ev : Evaluator
        Packs the result (:data:`~carsim.references.base.SCALAR` or ``ARRAY``).
    """
    (a, b, c, d, e, f, a1, b1, c1, d1, e1, a2, b2, c2, d2, a3, b3, c3,
     A, B, C, D, E, F, A1, B1, C1, D1, E1, A2, B2, C2, D2, A3, B3, C3) = k
    return ev.pack(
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
        from scipy.interpolate import (  # type: ignore[import-untyped]
            BSpline,
            PPoly,
            make_interp_spline,
        )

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

    @property
    def breaks(self) -> np.ndarray:
        """The spline's interval bounds [s], shape (P + 1,) (a copy)."""
        return np.array(self._breaks, dtype=float)

    @property
    def coefficients(self) -> np.ndarray:
        """Horner coefficients of each interval, shape (P, 36) (a copy; see ``horner``)."""
        return np.array(self._coef_array, dtype=float)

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
        return cls(times=tuple(times.tolist()), points=tuple(map(tuple, p.tolist())),
                   start=start, end=end)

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
    def waypoints(self) -> tuple[tuple[float, float], ...]:
        """The points the spline interpolates [m]."""
        return self.points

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
        return horner(self._coef[i], t - br[i], t, SCALAR)

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        br = np.asarray(self._breaks)
        inside = (t >= br[0]) & (t <= br[-1])
        if not np.all(inside):
            raise self._out_of_range(t[~inside][0].item())
        i = np.clip(np.searchsorted(br, t, side="right") - 1, 0, br.shape[0] - 2)
        return horner(tuple(self._coef_array[i].T), t - br[i], t, ARRAY)

    def describe(self) -> str:
        t0, t1 = self.t_range
        x, y = self.points[-1]
        return (
            f"waypoints: quintic spline through {len(self.times)} points over t in"
            f" [{t0:g}, {t1:g}] s, ending at ({x:g}, {y:g}) m, start={self.start},"
            f" end={self.end}"
        )
