"""The timing contract of a run: control periods, physics steps and the control-instant grid.

The one place where a period is checked against the physics timestep and a horizon against
the period (scenarios, the MuJoCo plant and the closed loop all call these).
"""

from __future__ import annotations

import math

import numpy as np

from carsim.errors import ConfigurationError

#: Relative tolerance for "duration is an integer multiple of the timestep": absorbs the
#: rounding of decimal periods (0.3 / 0.001 = 299.99999999999994), nothing larger.
PERIOD_RTOL = 1e-9


def control_steps(period: float, timestep: float, what: str = "control period") -> int:
    """Number of physics steps in a control period, validating the timing contract.

    Parameters
    ----------
    period : float
        Control period (or any ``advance`` duration) [s].
    timestep : float
        Physics timestep [s].
    what : str
        What the duration is, for the error message (e.g. ``"latency"``).

    Returns
    -------
    int
        ``period / timestep``, at least 1.

    Raises
    ------
    ConfigurationError
        If ``period`` is not a positive integer multiple of ``timestep``; the message
        proposes the two nearest valid periods.
    """
    if not (isinstance(period, int | float) and math.isfinite(period) and period > 0.0):
        raise ConfigurationError(f"{what} {period!r} s must be a positive finite number")
    ratio = period / timestep
    n = round(ratio)
    if n >= 1 and abs(ratio - n) <= PERIOD_RTOL * max(1.0, ratio):
        return int(n)
    lo = max(1, math.floor(ratio))
    hi = lo + 1 if lo >= ratio else math.ceil(ratio)
    raise ConfigurationError(
        f"{what} {period:g} s is not an integer multiple of the physics timestep"
        f" {timestep:g} s; use {round(lo * timestep, 12):g} or {round(hi * timestep, 12):g}"
    )


def time_grid(horizon: float, period: float) -> np.ndarray:
    """Control instants ``0, T, 2T, ..., horizon`` [s], shape (N + 1,).

    Raises
    ------
    ConfigurationError
        If ``horizon`` is not a positive integer multiple of ``period``.
    """
    if not (math.isfinite(horizon) and math.isfinite(period)) or period <= 0 or horizon <= 0:
        raise ConfigurationError(
            f"horizon {horizon!r} s and control period {period!r} s must be positive and finite"
        )
    n = round(horizon / period)
    if abs(n * period - horizon) > 1e-9 * horizon:
        raise ConfigurationError(
            f"horizon {horizon} s is not an integer multiple of the control period {period} s;"
            f" use {n * period:g} s"
        )
    return np.arange(n + 1) * period
