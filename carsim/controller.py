"""Dynamic feedback linearization tracking controller, Props. 3-4 of the paper.

The controller owns the dynamic compensator ``u1' = p1, p1' = mu1`` (17) and, by default,
the steering coordinate ``w' = mu2`` of (10)-(11). At each control instant it reads a
measurement ``(t, x, y, theta, psi)``, evaluates the law (26)-(27)

    v   = y_d''' - K2 (z'' - y_d'') - K1 (z' - y_d') - K0 (z - y_d)
    mu  = rho(x)^-1 (v - a(x))

and holds ``(mu1, mu2)`` constant until the next instant, integrating the compensator
exactly over the period. The same object drives the ideal kinematic model and the MuJoCo car.

Singularity policy
------------------
``det rho = beta(w) u1^2`` vanishes when the speed ``u1 -> 0`` and when the steering is
pressed against its limit (``|w| -> inf``, ``beta -> 0``). :class:`SingularityPolicy`
decides what happens:

* rho becomes singular (either cause below) while the reference has a goal (parking) and
  the car is within ``goal_tolerance`` of it: the controller **stops** — u1, p1, mu1, mu2
  are set to zero and stay zero (the paper's argument: the spot is reached exactly as rho
  becomes singular). On the ideal model the speed cause comes first; on a physical car any
  perturbation makes ``mu2 ~ 1 / (beta u1^2)`` grow as ``u1 -> 0``, so the steering runs
  to its limit first (MuJoCo car, paper parking run for 140 s: at t = 131 s, with
  ``|u1|`` = 2.5e-6 m/s, 0.04 mm from the goal).
* ``|u1| < min_speed`` otherwise: with ``on_zero_speed="raise"`` (default) a
  :class:`~carsim.errors.ControllerSingularityError` names the time, the state and the
  cause; with ``on_zero_speed="coast"`` the steering is frozen (``mu2 = 0``) and ``mu1`` is
  the least-squares solution of ``rho mu = v - a`` with ``mu2 = 0``, i.e. the projection of
  the demanded jerk on the heading. This carries the car through a speed reversal (a cusp);
  the full law resumes once ``|u1| >= min_speed``.
* ``|psi| >= M (1 - steering_margin)`` away from a goal (``beta`` collapses, the demanded
  path is tighter than the steering allows): a :class:`ControllerSingularityError`.

No command is ever NaN or infinite: a non-finite intermediate raises the same typed error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np

from carsim.errors import ConfigurationError, ControllerSingularityError, check_finite
from carsim.events import PolicyEvent
from carsim.kinematics import CarParams, beta, steering_from_w, w_from_steering
from carsim.law import (
    beta_t,
    coast_inputs_cs,
    demanded_terms,
    drift_terms_cs,
    eta1_t,
    tracking_inputs_cs,
    z_coordinates_cs,
)
from carsim.plant import Command, Measurement
from carsim.references import Reference, RefSample

WSource = Literal["integrator", "measured"]


def _check_hurwitz(name: str, coeffs: tuple[float, float, float]) -> None:
    """Raise unless ``s^3 + c2 s^2 + c1 s + c0`` has all roots in the open left half-plane."""
    check_finite(name, c2=coeffs[0], c1=coeffs[1], c0=coeffs[2])
    c2, c1, c0 = coeffs
    # Routh-Hurwitz for a monic cubic.
    if c2 > 0.0 and c0 > 0.0 and c2 * c1 > c0:
        return
    roots = np.roots([1.0, c2, c1, c0])
    shown = ", ".join(f"{r.real:+.4g}{r.imag:+.4g}j" for r in roots)
    raise ConfigurationError(
        f"{name}: polynomial s^3 + {c2:g} s^2 + {c1:g} s + {c0:g} is not Hurwitz; its roots are"
        f" [{shown}]. All roots need a negative real part (Routh-Hurwitz: c2 > 0, c0 > 0,"
        " c2*c1 > c0); give poles with negative real parts, e.g. poles=(-0.1, -0.2, -0.3)."
    )


def _coefficients_from_poles(name: str, poles: Sequence[complex]) -> tuple[float, float, float]:
    if len(poles) != 3:
        raise ConfigurationError(f"{name}: need exactly 3 poles, got {len(poles)}")
    p = np.asarray(poles, dtype=complex)
    if not np.all(np.isfinite(p)):
        raise ConfigurationError(f"{name}: poles must be finite, got {list(poles)}")
    if np.any(p.real >= 0.0):
        raise ConfigurationError(
            f"{name}: poles {list(poles)} must all have negative real parts for a Hurwitz"
            " polynomial"
        )
    c = np.poly(p)
    if np.max(np.abs(c.imag)) > 1e-12 * max(1.0, np.max(np.abs(c.real))):
        raise ConfigurationError(
            f"{name}: complex poles must come in conjugate pairs, got {list(poles)}"
        )
    return (float(c[1].real), float(c[2].real), float(c[3].real))


@dataclass(frozen=True, slots=True)
class Gains:
    """Coefficients of the two Hurwitz polynomials (25).

    Attributes
    ----------
    x : (lambda2, lambda1, lambda0)
        ``s^3 + lambda2 s^2 + lambda1 s + lambda0`` for the x chain [1/s, 1/s^2, 1/s^3].
    y : (gamma2, gamma1, gamma0)
        Same for the y chain.
    """

    x: tuple[float, float, float]
    y: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name, c in (("x gains (lambda2, lambda1, lambda0)", self.x),
                        ("y gains (gamma2, gamma1, gamma0)", self.y)):
            if len(c) != 3:
                raise ConfigurationError(f"{name}: need 3 coefficients, got {len(c)}")
            _check_hurwitz(name, (float(c[0]), float(c[1]), float(c[2])))
        object.__setattr__(self, "x", tuple(float(v) for v in self.x))
        object.__setattr__(self, "y", tuple(float(v) for v in self.y))

    @classmethod
    def from_poles(cls, x_poles: Sequence[complex], y_poles: Sequence[complex]) -> Gains:
        """Gains whose error dynamics (28) have the given poles [1/s]."""
        return cls(_coefficients_from_poles("x poles", x_poles),
                   _coefficients_from_poles("y poles", y_poles))

    def error_response(self, e0: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Closed-form solution of the error dynamics (28).

        Parameters
        ----------
        e0 : ndarray, shape (2, 3)
            Initial ``(e, e', e'')`` of the x and y errors [m, m/s, m/s^2].
        t : ndarray, shape (N,)
            Times since the start [s].

        Returns
        -------
        ndarray, shape (N, 2)
            Position errors ``(e_x, e_y)`` [m].
        """
        from scipy.linalg import expm  # only here: scipy dominates carsim's import time

        out = np.empty((len(t), 2))
        for axis, (c2, c1, c0) in enumerate((self.x, self.y)):
            A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-c0, -c1, -c2]])
            for i, ti in enumerate(t):
                out[i, axis] = (expm(A * ti) @ e0[axis])[0]
        return out


PAPER_PARKING_GAINS = Gains(x=(0.6, 0.11, 0.006), y=(0.9, 0.26, 0.024))
PAPER_CIRCLE_GAINS = Gains(x=(0.3, 0.03, 0.001), y=(0.3, 0.03, 0.001))


@dataclass(frozen=True, slots=True)
class SingularityPolicy:
    """What the controller does where ``det rho = beta u1^2`` vanishes (module docstring).

    Attributes
    ----------
    min_speed : float
        ``|u1|`` below which rho counts as singular [m/s].
    goal_tolerance : float
        Distance to the reference's goal within which a singular rho means "parked" [m].
    on_zero_speed : {"raise", "coast"}
        Away from a goal: raise a typed error, or coast through the zero-speed instant.
    steering_margin : float
        Relative margin to the steering limit: ``|psi| >= M (1 - margin)`` raises [-].
    """

    min_speed: float = 1e-6
    goal_tolerance: float = 1e-3
    on_zero_speed: Literal["raise", "coast"] = "raise"
    steering_margin: float = 1e-6

    def __post_init__(self) -> None:
        check_finite("SingularityPolicy", min_speed=self.min_speed,
                     goal_tolerance=self.goal_tolerance, steering_margin=self.steering_margin)
        if self.min_speed <= 0.0 or self.goal_tolerance <= 0.0:
            raise ConfigurationError("SingularityPolicy: min_speed and goal_tolerance must be > 0")
        if not 0.0 < self.steering_margin < 1.0:
            raise ConfigurationError("SingularityPolicy: steering_margin must lie in (0, 1)")
        if self.on_zero_speed not in ("raise", "coast"):
            raise ConfigurationError(
                f"SingularityPolicy: on_zero_speed={self.on_zero_speed!r}; use 'raise' or 'coast'"
            )


@dataclass(slots=True)
class ControllerState:
    """Compensator state: drive speed u1 [m/s], its rate p1 [m/s^2], steering coordinate w."""

    u1: float
    p1: float
    w: float


def tracking_inputs(theta: float, w: float, u1: float, b1: float, b2: float,
                    params: CarParams) -> tuple[float, float]:
    """``mu = rho^-1 (v - a)`` of eq. (27), with ``(b1, b2) = v - a`` [m/s^3]."""
    L, M = params.L, params.M
    return tracking_inputs_cs(math.cos(theta), math.sin(theta), beta_t(w, math.tanh(w), L, M),
                              u1, b1, b2)


def coast_inputs(theta: float, b1: float, b2: float) -> tuple[float, float]:
    """Coasting inputs: steering frozen, jerk = demanded jerk projected on the heading."""
    return coast_inputs_cs(math.cos(theta), math.sin(theta), b1, b2)


def coast_event(t: float, u1: float, start: bool) -> PolicyEvent:
    """The event of starting (``start``) or ending coasting at time ``t`` [s], speed ``u1``."""
    if start:
        return PolicyEvent(t, "coast_start", f"|u1| = {abs(u1):.3g} m/s: steering frozen")
    return PolicyEvent(t, "coast_end", f"|u1| = {abs(u1):.3g} m/s")


def parked_event(t: float, u1: float, dist: float, goal: tuple[float, float],
                 min_speed: float, at_limit: bool) -> PolicyEvent:
    """The event of parking at ``dist`` [m] from ``goal``: at the steering limit or too slow.

    ``u1`` [m/s] is the speed then, ``min_speed`` [m/s] the policy's.
    """
    if at_limit:
        why = f"steering at its limit (|psi| -> M) at |u1| = {abs(u1):.3g} m/s"
    else:
        why = f"|u1| = {abs(u1):.3g} m/s < {min_speed:g}"
    return PolicyEvent(t, "parked", f"{why}, {dist:.3g} m from the goal {goal}")


def check_reference(reference: object) -> Reference:
    """Ensure ``reference`` is a :class:`Reference` whose samples carry finite derivatives."""
    if not isinstance(reference, Reference):
        raise ConfigurationError(
            f"reference must be a carsim.references.Reference (position with 1st-3rd"
            f" derivatives), got {type(reference).__name__}"
        )
    t0 = reference.t_range[0] if math.isfinite(reference.t_range[0]) else 0.0
    s = reference.sample(t0)
    missing = [f.name for f in fields(RefSample)
               if not isinstance(getattr(s, f.name, None), float | int)
               or not math.isfinite(getattr(s, f.name))]
    if missing:
        raise ConfigurationError(
            f"reference {reference.describe()} lacks finite derivatives {missing} at t={t0};"
            " the controller needs position, velocity, acceleration and jerk"
        )
    return reference


@dataclass
class DFLController:
    """The tracking law (26)-(27) with its compensator, usable in sampled-data form.

    Parameters
    ----------
    params : CarParams
        Wheelbase and steering limit of the ideal model.
    gains : Gains
        Hurwitz coefficients of the x and y error dynamics.
    reference : Reference
        Desired flat output ``(x_d, y_d)`` with derivatives up to third order.
    policy : SingularityPolicy
        Behaviour where rho is singular.
    w_source : {"integrator", "measured"}
        ``"integrator"``: w is the compensator's own integrator ``w' = mu2`` (the measured
        psi is used only at reset). ``"measured"``: w is recomputed from the measured psi at
        every instant, ``w = artanh(psi / M)``.
    """

    params: CarParams
    gains: Gains
    reference: Reference
    policy: SingularityPolicy = field(default_factory=SingularityPolicy)
    w_source: WSource = "integrator"
    state: ControllerState = field(init=False)
    stopped: bool = field(init=False, default=False)
    coasting: bool = field(init=False, default=False)
    events: list[PolicyEvent] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        check_reference(self.reference)
        if self.w_source not in ("integrator", "measured"):
            raise ConfigurationError(
                f"w_source={self.w_source!r}; use 'integrator' or 'measured'"
            )
        self.state = ControllerState(0.0, 0.0, 0.0)

    def reset(self, measurement: Measurement, u1: float, p1: float = 0.0) -> None:
        """Initialise the compensator at the first measurement.

        Parameters
        ----------
        measurement : Measurement
            First measurement; its psi initialises w.
        u1 : float
            Initial drive speed [m/s]; must be nonzero (rho is singular at u1 = 0).
        p1 : float
            Initial acceleration [m/s^2].
        """
        check_finite("controller reset", u1=u1, p1=p1, psi=measurement.psi)
        if abs(u1) < self.policy.min_speed:
            raise ConfigurationError(
                f"initial speed u1(0) = {u1!r} m/s: the decoupling matrix rho (det = beta*u1^2)"
                " is singular at u1 = 0, so the law (27) is undefined at the start. Start"
                " moving, e.g. u1(0) = 0.1 m/s forward (or -0.1 to back up)."
            )
        self.state = ControllerState(u1, p1, w_from_steering(measurement.psi, self.params.M))
        self.stopped = False
        self.coasting = False
        self.events = []

    # -- the law ------------------------------------------------------------------------

    def law(self, t: float, x: float, y: float, theta: float, w: float, u1: float,
            p1: float) -> tuple[float, float]:
        """New inputs ``(mu1, mu2)`` of eq. (27) at one state, applying the policy.

        Returns ``(0, 0)`` once stopped; may switch to coasting (see module docstring).
        """
        if self.stopped:
            return 0.0, 0.0
        policy = self.policy
        at_limit = abs(math.tanh(w)) >= 1.0 - policy.steering_margin
        slow = abs(u1) < policy.min_speed
        if at_limit:
            self.steering_limit(t, x, y, theta, w, u1, p1)
            return 0.0, 0.0
        if slow and self._park_at_goal(t, x, y, u1, at_limit=False):
            return 0.0, 0.0
        b1, b2 = self.demanded(t, x, y, theta, w, u1, p1)

        if slow:
            if policy.on_zero_speed == "raise":
                self._singular(t, x, y, theta, w, u1, p1, "speed",
                               f"|u1| = {abs(u1):.3g} m/s < min_speed {policy.min_speed:g};"
                               " det rho = beta*u1^2 -> 0 away from any goal. For a"
                               " manoeuvre that reverses on purpose use"
                               " SingularityPolicy(on_zero_speed='coast')")
            if not self.coasting:
                self.coasting = True
                self.events.append(coast_event(t, u1, start=True))
            return coast_inputs(theta, b1, b2)
        if self.coasting:
            self.coasting = False
            self.events.append(coast_event(t, u1, start=False))
        mu1, mu2 = tracking_inputs(theta, w, u1, b1, b2, self.params)
        if not (math.isfinite(mu1) and math.isfinite(mu2)):
            self._singular(t, x, y, theta, w, u1, p1, "non_finite",
                           f"the law produced mu = ({mu1}, {mu2}) at det rho ="
                           f" {beta(w, self.params) * u1 * u1:.3g}")
        return mu1, mu2

    def steering_limit(self, t: float, x: float, y: float, theta: float, w: float, u1: float,
                       p1: float) -> None:
        """The policy where the steering reached its limit: park near a goal, else raise.

        Raises
        ------
        ControllerSingularityError
            With cause ``"steering_limit"``, unless the car is within ``goal_tolerance`` of
            the reference's goal (then the controller stops).
        """
        if not self._park_at_goal(t, x, y, u1, at_limit=True):
            self._singular(t, x, y, theta, w, u1, p1, "steering_limit",
                           "steering pressed against its limit |psi| -> M, so beta -> 0;"
                           " the reference curves tighter than the steering allows")

    def _park_at_goal(self, t: float, x: float, y: float, u1: float, at_limit: bool) -> bool:
        """Stop for good if the car is within ``goal_tolerance`` of the goal; say if it did."""
        goal = self.reference.goal
        if goal is None:
            return False
        dist = math.hypot(x - goal[0], y - goal[1])
        if dist > self.policy.goal_tolerance:
            return False
        self.stopped = True
        self.events.append(parked_event(t, u1, dist, goal, self.policy.min_speed, at_limit))
        return True

    def demanded(self, t: float, x: float, y: float, theta: float, w: float, u1: float,
                 p1: float) -> tuple[float, float]:
        """``v - a(x)``: the jerk the law demands beyond the drift, eqs. (23), (26) [m/s^3]."""
        ref = self.reference.sample(t)
        kx2, kx1, kx0 = self.gains.x
        ky2, ky1, ky0 = self.gains.y
        c, s = math.cos(theta), math.sin(theta)
        e = eta1_t(math.tanh(w), self.params.L, self.params.M)
        xd1, xd2, yd1, yd2 = z_coordinates_cs(c, s, e, u1, p1)
        a1, a2 = drift_terms_cs(c, s, e, u1, p1)
        return demanded_terms(xd1, xd2, yd1, yd2, a1, a2, x, y, ref.x, ref.y, ref.vx, ref.vy,
                              ref.ax, ref.ay, ref.jx, ref.jy, kx2, kx1, kx0, ky2, ky1, ky0)

    def _singular(self, t: float, x: float, y: float, theta: float, w: float, u1: float,
                  p1: float, cause: str, detail: str) -> None:
        state = {"x": x, "y": y, "theta": theta,
                 "psi": steering_from_w(w, self.params.M), "u1": u1, "p1": p1}
        raise ControllerSingularityError(t, state, cause, detail)

    # -- sampled-data use ---------------------------------------------------------------

    def update(self, measurement: Measurement, period: float) -> Command:
        """Command for the period ``[t, t + period)`` from a measurement at ``t``.

        Evaluates the law at the measured pose and the compensator state, holds
        ``(mu1, mu2)`` over the period and advances the compensator exactly to its end.

        Parameters
        ----------
        measurement : Measurement
            Measured ``(t, x, y, theta, psi)``.
        period : float
            Control period [s], > 0.

        Returns
        -------
        Command
            The command profile for the period (see :mod:`carsim.plant`).
        """
        st = self.state
        if self.w_source == "measured":
            M = self.params.M
            limit = M * (1.0 - self.policy.steering_margin)
            st.w = w_from_steering(max(-limit, min(limit, measurement.psi)), M)
        mu1, mu2 = self.law(measurement.t, measurement.x, measurement.y, measurement.theta,
                            st.w, st.u1, st.p1)
        if self.stopped:
            st.u1 = st.p1 = 0.0
        cmd = Command(measurement.t, st.u1, st.p1, mu1, st.w, mu2, self.params.M)
        T = period
        st.u1 += T * (st.p1 + 0.5 * mu1 * T)
        st.p1 += mu1 * T
        st.w += mu2 * T
        return cmd
