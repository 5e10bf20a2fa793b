"""The contract between the controller and a plant (ideal kinematic or MuJoCo).

The controller never knows which plant it drives: it receives a :class:`Measurement` at each
control instant and returns a :class:`Command`, which the plant applies until the next
instant.

A command is a *profile* over the control period, not a constant: the controller's
compensator (u1' = p1, p1' = mu1, w' = mu2) is a chain of integrators whose inputs
(mu1, mu2) are held constant over the period (zero-order hold), so the physical commands it
implies are known in closed form at every instant ``tau`` in ``[0, T)`` of the period:

    u1(tau)  = u1 + p1 tau + mu1 tau^2 / 2
    psi(tau) = M tanh(w + mu2 tau)

A plant evaluates this profile as finely as it steps (every physics step for MuJoCo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from carsim.kinematics import CarParams, CarState


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the controller is allowed to know at a control instant.

    Attributes
    ----------
    t : float
        Time the measurement refers to [s].
    x, y : float
        Rear-axle midpoint [m].
    theta : float
        Heading [rad], continuous (unwrapped) across the run.
    psi : float
        Bicycle-equivalent steering angle [rad].
    """

    t: float
    x: float
    y: float
    theta: float
    psi: float


@dataclass(frozen=True, slots=True)
class Command:
    """A command profile valid over one control period, starting at time ``t``.

    Attributes
    ----------
    t : float
        Start of the period [s].
    u1, p1, mu1 : float
        Drive speed [m/s], its rate [m/s^2] at ``t``, and the held jerk [m/s^3].
    w, mu2 : float
        Steering coordinate at ``t`` [-] and its held rate [1/s].
    M : float
        Steering limit [rad] of ``psi = M tanh(w)``.
    """

    t: float
    u1: float
    p1: float
    mu1: float
    w: float
    mu2: float
    M: float

    def speed(self, tau: float) -> float:
        """Commanded rear-axle speed ``u1`` [m/s] at ``tau`` [s] into the period."""
        return self.u1 + tau * (self.p1 + 0.5 * self.mu1 * tau)

    def steering(self, tau: float) -> float:
        """Commanded steering angle ``psi`` [rad] at ``tau`` [s] into the period."""
        return self.M * math.tanh(self.w + self.mu2 * tau)

    def steering_rate(self, tau: float) -> float:
        """Commanded steering rate ``u2 = M sech^2(w) mu2`` [rad/s] at ``tau`` [s].

        ``sech^2 x = 4 e^{-2|x|} / (1 + e^{-2|x|})^2`` has no overflow for any ``w``
        (``cosh`` overflows past |x| = 710, with the steering pressed against its limit).
        """
        e = math.exp(-2.0 * abs(self.w + self.mu2 * tau))
        return self.M * (4.0 * e / ((1.0 + e) * (1.0 + e))) * self.mu2


class Plant(Protocol):
    """A vehicle the closed loop can drive: ideal kinematic or simulated physics."""

    params: CarParams

    def reset(self, state: CarState, speed: float) -> Measurement:
        """Place the car at ``state`` moving at ``speed`` [m/s]; return the first measurement."""
        ...

    def advance(self, command: Command, duration: float) -> Measurement:
        """Apply ``command`` for ``duration`` [s]; return the measurement at the end."""
        ...

    def true_state(self) -> CarState:
        """Ground truth for logging and metrics; never given to the controller."""
        ...

    def diagnostics(self) -> dict[str, float]:
        """Extra ground-truth signals for logging (e.g. lateral slip speed) [SI units]."""
        ...


@runtime_checkable
class QposPlant(Plant, Protocol):
    """A plant with a simulator state worth logging for rendering (the MuJoCo plant)."""

    def qpos(self) -> np.ndarray:
        """The model's generalized positions now, shape (nq,) (a copy)."""
        ...
