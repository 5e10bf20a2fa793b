"""Closed-form references: parking, circle, figure eight, lane change, shuttle.

Each writes its formula once, as ``_evaluate(t, ev)`` (see
:class:`~carsim.references.base.ClosedFormReference`), evaluated on floats by ``sample`` and on
arrays by ``sample_array``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from carsim.errors import ConfigurationError, check_finite
from carsim.references.base import (
    ClosedFormReference,
    Evaluator,
    Out,
    Real,
    coerce_finite,
    require_nonzero,
    require_positive,
)

# --------------------------------------------------------------------------- 1. parking


@dataclass(frozen=True, slots=True)
class ParkingReference(ClosedFormReference):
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
        coerce_finite(self, "x0", "y0", "x_goal", "y_goal", "r1", "r2")
        require_positive(self, "r1", "1/s")
        require_positive(self, "r2", "1/s")

    @classmethod
    def example(cls) -> ParkingReference:
        """The paper's Simulation 4.1: from (1, 10) to (0, 0), r1 = 0.15, r2 = 0.20."""
        return cls(x0=1.0, y0=10.0)

    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        r1, r2 = self.r1, self.r2
        ex = ev.exp(-r1 * t)
        ey = ev.exp(-r2 * t)
        kx = (self.x0 - self.x_goal) * ex
        ky = (self.y0 - self.y_goal) * ey
        # x0*e + xg*(1 - e) == A1*e + xg, written so that t = 0 gives x0 exactly.
        return ev.pack(
            t,
            self.x0 * ex + self.x_goal * (1.0 - ex),
            self.y0 * ey + self.y_goal * (1.0 - ey),
            -r1 * kx, -r2 * ky,
            r1 * r1 * kx, r2 * r2 * ky,
            -r1 * r1 * r1 * kx, -r2 * r2 * r2 * ky,
        )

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
class CircleReference(ClosedFormReference):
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
        coerce_finite(self, "R", "omega", "cx", "cy", "phase")
        require_positive(self, "R", "m")
        require_nonzero(self, "omega", "rad/s",
                        "positive = counter-clockwise, negative = clockwise")

    @classmethod
    def example(cls) -> CircleReference:
        """The paper's Simulation 4.2: R = 15 m, omega = 0.017 rad/s about the origin."""
        return cls()

    @property
    def speed(self) -> float:
        """Constant desired speed ``R |omega|`` [m/s]."""
        return self.R * abs(self.omega)

    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        R, w = self.R, self.omega
        th = w * t + self.phase
        c = ev.cos(th)
        s = ev.sin(th)
        Rw = R * w
        Rw2 = Rw * w
        Rw3 = Rw2 * w
        return ev.pack(
            t, self.cx + R * c, self.cy + R * s,
            -Rw * s, Rw * c,
            -Rw2 * c, -Rw2 * s,
            Rw3 * s, -Rw3 * c,
        )

    def describe(self) -> str:
        sense = "counter-clockwise" if self.omega > 0 else "clockwise"
        return (
            f"circle: R = {self.R:g} m about ({self.cx:g}, {self.cy:g}) m, omega = {self.omega:g}"
            f" rad/s ({sense}, speed {self.speed:g} m/s), phase = {self.phase:g} rad"
        )


# --------------------------------------------------------------------------- 3. figure eight


@dataclass(frozen=True, slots=True)
class FigureEightReference(ClosedFormReference):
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
        coerce_finite(self, "a", "omega", "cx", "cy")
        require_positive(self, "a", "m")
        require_nonzero(self, "omega", "rad/s", "its sign sets the direction of travel")

    @classmethod
    def example(cls) -> FigureEightReference:
        """An eight 30 m by 7.5 m, speed between 0.1 and 0.25 m/s (paper-like speeds)."""
        return cls(a=15.0, omega=0.012)

    def speed_bounds(self) -> tuple[float, float]:
        """Minimum and maximum desired speed ``(a|w| sqrt(7)/4, a|w| sqrt(2))`` [m/s]."""
        aw = self.a * abs(self.omega)
        return (aw * math.sqrt(7.0) / 4.0, aw * math.sqrt(2.0))

    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        a, w = self.a, self.omega
        phi = w * t
        s1 = ev.sin(phi)
        c1 = ev.cos(phi)
        s2 = ev.sin(2.0 * phi)
        c2 = ev.cos(2.0 * phi)
        aw = a * w
        aw2 = aw * w
        aw3 = aw2 * w
        return ev.pack(
            t, self.cx + a * s1, self.cy + 0.5 * a * s2,
            aw * c1, aw * c2,
            -aw2 * s1, -2.0 * aw2 * s2,
            -aw3 * c1, -4.0 * aw3 * c2,
        )

    def describe(self) -> str:
        lo, hi = self.speed_bounds()
        return (
            f"figure_eight: lemniscate of Gerono, a = {self.a:g} m, omega = {self.omega:g} rad/s,"
            f" centre ({self.cx:g}, {self.cy:g}) m, speed in [{lo:.3g}, {hi:.3g}] m/s"
        )


# --------------------------------------------------------------------------- 4. lane change


def smoothstep7(u: Real) -> tuple[Real, Real, Real, Real]:
    """Septic smoothstep ``s(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7`` and ``s', s'', s'''``.

    ``u`` must already be clamped to [0, 1]; ``s(0) = 0``, ``s(1) = 1``, and ``s', s'', s'''``
    vanish at both ends, so the step extended by constants is C3.
    """
    v = 1.0 - u
    uv = u * v
    return (
        u * u * u * u * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))),
        140.0 * uv * uv * uv,
        420.0 * uv * uv * (1.0 - 2.0 * u),
        840.0 * uv * (5.0 * u * u - 5.0 * u + 1.0),
    )


@dataclass(frozen=True, slots=True)
class LaneChangeReference(ClosedFormReference):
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
        coerce_finite(self, "speed", "offset", "t_change", "duration", "x0", "y0")
        require_nonzero(self, "speed", "m/s", "negative drives towards -x")
        require_positive(self, "duration", "s")

    @classmethod
    def example(cls) -> LaneChangeReference:
        """0.5 m/s along x, a 3 m shift to the left centred at t = 30 s, lasting 12 s."""
        return cls(speed=0.5, offset=3.0, t_change=30.0, duration=12.0)

    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        D = self.duration
        s0, s1, s2, s3 = smoothstep7(ev.clip01((t - self.t_change) / D + 0.5))
        k1 = self.offset / D
        k2 = k1 / D
        k3 = k2 / D
        return ev.pack(
            t, self.x0 + self.speed * t, self.y0 + self.offset * s0,
            self.speed, k1 * s1,
            0.0, k2 * s2,
            0.0, k3 * s3,
        )

    def describe(self) -> str:
        return (
            f"lane_change: {self.speed:g} m/s along x from ({self.x0:g}, {self.y0:g}) m, lateral"
            f" shift {self.offset:g} m centred at t = {self.t_change:g} s over {self.duration:g} s"
        )


# --------------------------------------------------------------------------- 5. shuttle


@dataclass(frozen=True, slots=True)
class ShuttleReference(ClosedFormReference):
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
        coerce_finite(self, "amplitude", "omega", "x0", "y0", "heading")
        require_positive(self, "amplitude", "m")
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

    @property
    def direction(self) -> tuple[float, float]:
        """Unit vector ``(cos heading, sin heading)`` of the stroke."""
        return self._ux, self._uy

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

    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        w = self.omega
        Aw = self.amplitude * w
        Aw2 = Aw * w
        Aw3 = Aw2 * w
        s = ev.sin(w * t)
        c = ev.cos(w * t)
        ux, uy = self._ux, self._uy
        q0 = self.amplitude * s
        q1 = Aw * c
        q2 = -Aw2 * s
        q3 = -Aw3 * c
        return ev.pack(
            t, self.x0 + q0 * ux, self.y0 + q0 * uy,
            q1 * ux, q1 * uy,
            q2 * ux, q2 * uy,
            q3 * ux, q3 * uy,
        )

    def describe(self) -> str:
        return (
            f"shuttle: forward/reverse along heading {self.heading:g} rad about"
            f" ({self.x0:g}, {self.y0:g}) m, amplitude {self.amplitude:g} m, omega ="
            f" {self.omega:g} rad/s, speed zero at t = (pi/2 + k pi)/{self.omega:g} s"
        )
