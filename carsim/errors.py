"""Typed errors of carsim, and the small validation helpers that raise them."""

from __future__ import annotations

import math
import numbers


class CarsimError(Exception):
    """Base class of every error carsim raises on purpose."""


class ConfigurationError(CarsimError, ValueError):
    """A parameter, scenario or input is invalid; the message says how to fix it."""


class RunError(CarsimError):
    """A run stopped before its horizon: the one shape of every run-time failure.

    Attributes
    ----------
    t : float
        Simulation time at which it happened [s].
    cause : str
        Short machine-readable reason (``"speed"``, ``"steering_limit"``, a simulator
        warning, ``"diverged"``, ...).
    state : dict[str, float] or None
        Measured and compensator state at that time, where known.
    """

    def __init__(self, t: float, cause: str, state: dict[str, float] | None = None) -> None:
        self.t = t
        self.cause = cause
        self.state = dict(state) if state is not None else None
        super().__init__(f"run stopped at t = {t:.6g} s: {cause}")

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes (batch runs)
        return (type(self), (self.t, self.cause, self.state))


class ControllerSingularityError(RunError):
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
        shown = ", ".join(f"{k}={v:.6g}" for k, v in state.items())
        self.detail = detail
        Exception.__init__(
            self, f"controller singular at t = {t:.6g} s ({cause}): {detail}. State: {shown}")
        self.t, self.cause, self.state = t, cause, dict(state)

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes (batch runs)
        return (type(self), (self.t, self.state, self.cause, self.detail))


class SimulationError(RunError):
    """The simulation diverged, warned, or left the domain where its results mean anything.

    ``cause`` is what happened (a simulator warning, a divergence), in words.
    """

    def __init__(self, t: float, cause: str) -> None:
        Exception.__init__(self, f"simulation stopped at t = {t:.6g} s: {cause}")
        self.t, self.cause, self.state = t, cause, None

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes (batch runs)
        return (type(self), (self.t, self.cause))


def failure_fields(exc: BaseException) -> tuple[str | None, float | None,
                                                 dict[str, float] | None]:
    """``(cause, t, state)`` of an exception: a :class:`RunError`'s, else ``None``s."""
    if isinstance(exc, RunError):
        return exc.cause, float(exc.t), dict(exc.state) if exc.state is not None else None
    return None, None, None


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
