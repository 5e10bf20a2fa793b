"""`carsim validate` prints its checks as `carsim run` does: units that fit, honest digits."""

import math

from carsim.cli import _format_checks
from carsim.metrics import Check


def test_validate_prints_lengths_in_the_unit_that_fits_with_the_side_of_the_bound() -> None:
    table = _format_checks([Check("circle", "physics_steady_error", 0.020030, 0.02, "m"),
                            Check("parking", "max_trajectory_distance", 0.0005685, 0.01, "m")])
    failing = next(r for r in table.splitlines() if "physics_steady_error" in r)
    assert "2.003 cm" in failing and "FAIL" in failing
    passing = next(r for r in table.splitlines() if "max_trajectory_distance" in r)
    assert "0.569 mm" in passing and "1 cm" in passing and "PASS" in passing
    assert "0.0005685" not in table


def test_a_check_a_failed_run_could_not_make_keeps_its_unit_and_no_question_mark() -> None:
    row = _format_checks([Check("x", "physics_steady_error", math.nan, 0.01, "?")]).splitlines()[-1]
    assert "1 cm" in row and "?" not in row and "FAIL" in row
