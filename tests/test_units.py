"""Lengths and speeds shown in the unit that fits their magnitude."""

import math

import pytest

from carsim.units import (
    format_against,
    format_bound,
    format_length,
    format_quantity,
    format_speed,
    metric_unit,
)


@pytest.mark.parametrize(("metres", "text"), [
    (0.000568, "0.568 mm"),   # parking's goal distance: mm, never "0.1 cm"
    (0.0099, "9.9 mm"),
    (0.01, "1 cm"),           # 1 cm is the first length shown in cm
    (0.0241, "2.41 cm"),
    (1.0, "1 m"),
    (15.0, "15 m"),
    (-0.003, "-3 mm"),
    (0.0, "0 mm"),
    (1.38e-10, "1.38e-07 mm"),
])
def test_lengths_pick_the_unit_of_their_magnitude(metres: float, text: str) -> None:
    assert format_length(metres) == text


def test_speeds_below_a_decimetre_per_second_are_in_mm_per_s() -> None:
    assert format_speed(0.000186) == "0.186 mm/s"
    assert format_speed(0.0999) == "99.9 mm/s"
    assert format_speed(0.75) == "0.75 m/s"


def test_non_finite_values_are_shown_not_hidden() -> None:
    assert format_length(math.nan) == "nan m"
    assert format_speed(math.inf) == "inf m/s"


def test_other_units_are_left_in_si() -> None:
    assert format_quantity(1.0472, "rad") == "1.05 rad"
    assert format_quantity(0.002, "m") == "2 mm"
    assert format_quantity(0.05, "m/s") == "50 mm/s"


@pytest.mark.parametrize(("value", "bound", "text"), [
    (0.020030, 0.02, "2.003 cm"),     # FAILs: never printed as "2 cm" beside "<= 2 cm"
    (0.019996, 0.02, "1.9996 cm"),    # passes, by a hair
    (0.000568, 0.01, "0.568 mm"),    # far from the bound: three digits, its own unit
    (0.02, 0.02, "2 cm"),             # on the bound: passes (<=), shown as it is
    (1.0001, 1.0, "1.0001 rad"),
])
def test_a_checked_value_shows_its_side_of_the_tolerance(value: float, bound: float,
                                                         text: str) -> None:
    assert format_against(value, bound, "rad" if text.endswith("rad") else "m") == text


def test_a_bound_without_a_metric_keeps_its_unit() -> None:
    assert format_bound(0.01, "physics_steady_error") == "1 cm"
    assert format_bound(0.05, "lateral_slip_max") == "50 mm/s"
    assert format_bound(0.1, "max_heading_difference") == "0.1 rad"
    assert format_bound(3.0, "some_new_metric") == "3 (SI)"
    assert metric_unit("sampling_max_distance") == "m"
