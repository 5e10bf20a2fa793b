"""The timing contract: periods against the physics timestep, horizons against the period."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.timing import control_steps, time_grid


@pytest.mark.parametrize(("period", "timestep", "steps"), [
    (0.01, 0.001, 10), (0.001, 0.001, 1), (0.3, 0.001, 300),  # 0.3 / 0.001 = 299.999...
    (0.02, 0.002, 10), (0.05, 0.0005, 100),
])
def test_control_steps_of_valid_periods(period: float, timestep: float, steps: int) -> None:
    n = control_steps(period, timestep)
    assert n == steps and type(n) is int


@pytest.mark.parametrize(("period", "proposal"), [
    (0.0015, "use 0.001 or 0.002"), (0.0105, "use 0.01 or 0.011"),
    (0.0005, "use 0.001 or 0.002"),  # shorter than one step: the shortest valid periods
])
def test_a_period_off_the_step_grid_gets_the_two_nearest_valid_ones(period: float,
                                                                    proposal: str) -> None:
    with pytest.raises(ConfigurationError, match="not an integer multiple of the physics "
                                                 f"timestep 0.001 s; {proposal}$"):
        control_steps(period, 0.001)


@pytest.mark.parametrize("period", [0.0, -0.01, math.nan, math.inf, "0.01", None])
def test_a_period_that_is_not_a_positive_number_is_named(period: object) -> None:
    with pytest.raises(ConfigurationError, match=r"^control period .* must be a positive"):
        control_steps(period, 0.001)  # type: ignore[arg-type]


def test_the_message_names_what_the_duration_is() -> None:
    with pytest.raises(ConfigurationError, match=r"^latency 0.0025 s is not an integer"):
        control_steps(0.0025, 0.001, what="latency")
    with pytest.raises(ConfigurationError, match=r"^latency -1 s must be a positive"):
        control_steps(-1, 0.001, what="latency")


def test_time_grid_is_every_period_up_to_the_horizon() -> None:
    assert time_grid(1.0, 0.25).tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    t = time_grid(100.0, 0.01)
    assert len(t) == 10_001 and t[0] == 0.0 and t[-1] == 100.0
    assert np.all(np.diff(t) > 0.0)


@pytest.mark.xfail(strict=True, reason="time_grid returns k * period, which can end an ulp "
                   "past the horizon (0.7 s at 0.01 s ends at 0.7000000000000001), while its "
                   "docstring promises a grid ending on the horizon")
def test_time_grid_ends_on_the_horizon_exactly() -> None:
    assert time_grid(0.7, 0.01)[-1] == 0.7


def test_a_horizon_off_the_period_grid_gets_a_proposal() -> None:
    with pytest.raises(ConfigurationError, match=r"horizon 1.0 s is not an integer multiple "
                                                 r"of the control period 0.3 s; use 0.9 s"):
        time_grid(1.0, 0.3)


@pytest.mark.parametrize(("horizon", "period"), [
    (0.0, 0.01), (-1.0, 0.01), (1.0, 0.0), (1.0, -0.01), (math.nan, 0.01), (1.0, math.inf),
])
def test_time_grid_rejects_non_positive_or_non_finite(horizon: float, period: float) -> None:
    with pytest.raises(ConfigurationError, match="must be positive and finite"):
        time_grid(horizon, period)
