"""Lengths and speeds shown in the unit that fits their magnitude."""

import math

import pytest

from carsim.units import format_length, format_quantity, format_speed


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
