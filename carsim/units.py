"""Numbers for people: lengths, speeds and times in the unit that fits their magnitude.

A result of 0.57 mm is shown as ``0.57 mm``, not ``0.1 cm`` or ``5.7e-04 m``; the value
itself always stays in SI units everywhere else.
"""

from __future__ import annotations

import math

#: (upper bound [SI], factor, suffix): lengths below 1 cm in mm (the scale at which
#: physics and kinematics differ), below 1 m in cm, else m.
_LENGTH_UNITS = ((1e-2, 1e3, "mm"), (1.0, 1e2, "cm"), (math.inf, 1.0, "m"))
#: Speeds below 0.1 m/s (slip, creep) in mm/s, else m/s.
_SPEED_UNITS = ((0.1, 1e3, "mm/s"), (math.inf, 1.0, "m/s"))


#: Most significant digits :func:`format_against` shows (beyond them a float has no more).
_MAX_DIGITS = 15
#: Units of the metrics by name ending, longest first (:func:`metric_unit`).
_METRIC_UNITS = (("heading_difference", "rad"), ("steering_error_rms", "rad"),
                 ("steering_error_max", "rad"), ("steering_max_abs", "rad"),
                 ("lateral_slip_rms", "m/s"), ("lateral_slip_max", "m/s"),
                 ("speed_error_rms", "m/s"), ("speed_error_max", "m/s"),
                 ("_error_difference", "m"), ("_distance", "m"), ("_error", "m"))


def _unit_of(value: float, table: tuple[tuple[float, float, str], ...]) -> tuple[float, str]:
    """(factor, suffix) of the first unit of ``table`` whose upper bound exceeds ``value``."""
    for bound, factor, suffix in table:
        if abs(value) < bound:
            return factor, suffix
    raise AssertionError("unreachable: the last bound is infinite")


def _scaled(value: float, table: tuple[tuple[float, float, str], ...], si: str, zero: str,
            digits: int) -> str:
    """``value`` [``si``] in the first unit of ``table`` whose upper bound exceeds it."""
    if not math.isfinite(value):
        return f"{value} {si}"  # shown as it is: nothing hidden
    if value == 0.0:
        return zero
    factor, suffix = _unit_of(value, table)
    return f"{value * factor:.{digits}g} {suffix}"


def format_length(metres: float, digits: int = 3) -> str:
    """A length [m] with the unit that fits it: ``0.568 mm``, ``2.41 cm``, ``15 m``."""
    return _scaled(metres, _LENGTH_UNITS, "m", "0 mm", digits)


def format_speed(metres_per_second: float, digits: int = 3) -> str:
    """A speed [m/s] with the unit that fits it: ``0.186 mm/s``, ``0.75 m/s``."""
    return _scaled(metres_per_second, _SPEED_UNITS, "m/s", "0 m/s", digits)


def format_quantity(value: float, unit: str, digits: int = 3) -> str:
    """``value`` in SI ``unit`` as text, rescaled for lengths and speeds, else ``4.2 rad``."""
    if unit == "m":
        return format_length(value, digits)
    if unit == "m/s":
        return format_speed(value, digits)
    if not math.isfinite(value):
        return f"{value} {unit}"
    return f"{value:.{digits}g} {unit}".rstrip()


def _table(unit: str) -> tuple[tuple[float, float, str], ...] | None:
    return {"m": _LENGTH_UNITS, "m/s": _SPEED_UNITS}.get(unit)


def format_against(value: float, bound: float, unit: str, digits: int = 3) -> str:
    """``value`` [``unit``] with enough digits to show on which side of ``bound`` it lies.

    ``0.020030`` m against a 2 cm bound is ``2.003 cm``, never ``2 cm``; a value far from its
    bound keeps ``digits`` significant digits, in the unit that fits it.
    """
    if not (math.isfinite(value) and math.isfinite(bound)) or value in (bound, 0.0):
        return format_quantity(value, unit, digits)
    table = _table(unit)
    factor, suffix = _unit_of(value, table) if table is not None else (1.0, unit)
    for d in range(digits, _MAX_DIGITS + 1):
        shown = float(f"{value * factor:.{d}g}") / factor
        if (shown > bound) == (value > bound) and shown != bound:
            break
    return f"{value * factor:.{d}g} {suffix}".rstrip()


def metric_unit(name: str) -> str | None:
    """The SI unit of metric ``name`` before any run has made it, or None if unknown.

    For a check that could not be made (a skipped check, a failed run), whose tolerance is
    still shown in its unit.
    """
    return next((unit for end, unit in _METRIC_UNITS if name.endswith(end)), None)


def format_bound(bound: float, name: str, unit: str | None = None) -> str:
    """Tolerance ``bound`` of metric ``name`` as text, in ``unit`` or the metric's own unit;
    a bare SI number, said to be SI, where neither is known."""
    unit = unit if unit not in (None, "?") else metric_unit(name)
    return format_quantity(bound, unit) if unit is not None else f"{bound:g} (SI)"
