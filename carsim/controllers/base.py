"""The controller protocol, the command a Python controller gives, and its adapter to the loop.

A controller is any object with two methods::

    reset(scenario, first)   # once, before the run: the scenario and the first measurement
    update(measurement)      # once per control instant -> Drive (or a full Command)

and, optionally, ``signals() -> dict[str, float]``: its internal signals at the last update,
logged as CSV columns ``ctrl_{name}`` next to the plant's. The closed loops
(:mod:`carsim.simulate`) drive it through :class:`PythonController`, which turns each
:class:`Drive` into the plants' :class:`~carsim.plant.Command` profile.

The steering servo of a :class:`Drive`
--------------------------------------
``Drive(speed, steering)`` asks for the rear-axle speed ``speed`` [m/s] and the steering
angle ``steering`` [rad] *at the end of the period*. Over the period ``[t, t + T)`` both
move there continuously from where the previous command left them:

    u1(tau)  = u1_prev + (speed - u1_prev) tau / T                   (linear ramp)
    psi(tau) = M tanh(w_prev + (w_target - w_prev) tau / T),  w_target = artanh(steering / M)

i.e. the plants' command profile with ``p1 = (speed - u1_prev) / T``, ``mu1 = 0`` and
``mu2 = (w_target - w_prev) / T``. The steering target is clipped to
``|steering| <= M (1 - steering_margin)`` (the scenario's policy). A controller that wants
the profile itself returns a :class:`~carsim.plant.Command` instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from carsim.errors import ControllerSingularityError
from carsim.events import PolicyEvent
from carsim.kinematics import CarParams, w_from_steering
from carsim.plant import Command, Measurement
from carsim.references import Reference


class ScenarioView(Protocol):
    """What a controller may read of the scenario at reset (a :class:`carsim.Scenario`)."""

    @property
    def reference(self) -> Reference:
        """The desired trajectory of the rear-axle midpoint."""
        ...

    @property
    def params(self) -> CarParams:
        """Wheelbase L [m] and steering limit M [rad] of the ideal model."""
        ...

    @property
    def control_period(self) -> float:
        """Control period T [s]: ``update`` is called every T."""
        ...

    @property
    def horizon(self) -> float:
        """Length of the run [s]."""
        ...

    @property
    def u1(self) -> float:
        """Initial rear-axle speed [m/s] (the plant starts moving at it)."""
        ...


@dataclass(frozen=True, slots=True)
class Drive:
    """A drive speed and a steering angle, both reached at the end of the control period.

    Attributes
    ----------
    speed : float
        Rear-axle speed at the end of the period [m/s].
    steering : float
        Bicycle-equivalent steering angle at the end of the period [rad].
    """

    speed: float
    steering: float


@runtime_checkable
class Controller(Protocol):
    """A tracking controller called once per control period (module docstring)."""

    def reset(self, scenario: ScenarioView, first: Measurement) -> None:
        """Prepare a run of ``scenario`` from its first measurement (at t = 0)."""
        ...

    def update(self, measurement: Measurement) -> Drive | Command:
        """The command for the period that starts at ``measurement.t``."""
        ...


class PythonController:
    """A :class:`Controller` as the closed loops drive it (``reset(m, u1, p1)``, ``update(m, T)``).

    Parameters
    ----------
    controller : Controller
        The user's or a built-in controller.
    scenario : ScenarioView
        The scenario it runs (its reference, car, period; a :class:`carsim.Scenario`).
    steering_margin : float
        Relative margin to the steering limit M of a :class:`Drive`'s target [-].
    """

    def __init__(self, controller: Controller, scenario: ScenarioView,
                 steering_margin: float) -> None:
        self.controller = controller
        self.scenario = scenario
        self.params = scenario.params
        self.reference = scenario.reference
        self.limit = scenario.params.M * (1.0 - steering_margin)
        self._u1 = 0.0
        self._w = 0.0

    @property
    def name(self) -> str:
        """The controller's class name."""
        return type(self.controller).__name__

    @property
    def events(self) -> list[PolicyEvent]:
        """The controller's events (its ``events`` attribute, if it has one)."""
        return list(getattr(self.controller, "events", ()))

    def reset(self, measurement: Measurement, u1: float, p1: float = 0.0) -> None:
        """Start at ``measurement`` moving at ``u1`` [m/s]; ``p1`` is a DFL quantity, unused."""
        self._u1 = u1
        self._w = w_from_steering(measurement.psi, self.params.M)
        self.controller.reset(self.scenario, measurement)

    def update(self, measurement: Measurement, period: float) -> Command:
        """The plants' command profile for ``[t, t + period)`` (module docstring)."""
        out = self.controller.update(measurement)
        M = self.params.M
        if isinstance(out, Command):
            cmd = out
        elif isinstance(out, Drive):
            speed, steering = float(out.speed), float(out.steering)
            if not (math.isfinite(speed) and math.isfinite(steering)):
                raise ControllerSingularityError(
                    measurement.t, {"x": measurement.x, "y": measurement.y,
                                    "theta": measurement.theta, "psi": measurement.psi},
                    "non_finite", f"{self.name} returned {out!r}")
            psi = max(-self.limit, min(self.limit, steering))
            w_end = w_from_steering(psi, M)
            cmd = Command(measurement.t, self._u1, (speed - self._u1) / period, 0.0, self._w,
                          (w_end - self._w) / period, M)
        else:
            raise TypeError(f"{self.name}.update returned {type(out).__name__}; return a"
                            " carsim.controllers.Drive(speed, steering) or a carsim.plant.Command")
        self._u1 = cmd.speed(period)
        self._w = cmd.w + cmd.mu2 * period
        return cmd

    def signals(self) -> dict[str, float]:
        """The controller's logged signals at the last update (``{}`` if it logs none)."""
        of = getattr(self.controller, "signals", None)
        return dict(of()) if callable(of) else {}


__all__ = ["Controller", "Drive", "PythonController", "ScenarioView"]
