"""Typed errors of carsim, and the small validation helpers that raise them."""

from __future__ import annotations

import math
import numbers


class CarsimError(Exception):
    """Base class of every error carsim raises on purpose."""


class ConfigurationError(CarsimError, ValueError):
    """A parameter, scenario or input is invalid; the message says how to fix it."""


class ControllerSingularityError(CarsimError):
    """The decoupling matrix rho became (nearly) singular during a run.

    Attributes
    ----------
    t : float
        Simulation time at which it happened [s].
    state : dict[str, float]
        Measured state and compensator state at that time.
    cause : str
        ``"speed"`` (u1 -> 0) or ``"steering_limit"`` (|w| large, beta -> 0).
    """

    def __init__(self, t: float, state: dict[str, float], cause: str, detail: str) -> None:
        self.t = t
        self.state = dict(state)
        self.cause = cause
        shown = ", ".join(f"{k}={v:.6g}" for k, v in state.items())
        self.detail = detail
        super().__init__(
            f"controller singular at t = {t:.6g} s ({cause}): {detail}. State: {shown}"
        )

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes (batch runs)
        return (type(self), (self.t, self.state, self.cause, self.detail))


class SimulationError(CarsimError):
    """The simulation diverged, warned, or left the domain where its results mean anything."""

    def __init__(self, t: float, what: str) -> None:
        self.t = t
        self.what = what
        super().__init__(f"simulation stopped at t = {t:.6g} s: {what}")

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes (batch runs)
        return (type(self), (self.t, self.what))


def check_finite(owner: str, **values: float) -> None:
    """Raise :class:`ConfigurationError` naming every non-finite or non-numeric value."""
    bad = []
    for name, value in values.items():
        if type(value) is float and math.isfinite(value):
            continue  # the common case, without the slower abstract-class check
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(value))
        if not ok:
            bad.append(f"{name}={value!r}")
    if bad:
        raise ConfigurationError(
            f"{owner}: values must be finite real numbers, got {', '.join(bad)}"
        )
