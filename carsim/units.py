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


def _scaled(value: float, table: tuple[tuple[float, float, str], ...], si: str, zero: str,
            digits: int) -> str:
    """``value`` [``si``] in the first unit of ``table`` whose upper bound exceeds it."""
    if not math.isfinite(value):
        return f"{value} {si}"  # shown as it is: nothing hidden
    if value == 0.0:
        return zero
    for bound, factor, suffix in table:
        if abs(value) < bound:
            return f"{value * factor:.{digits}g} {suffix}"
    raise AssertionError("unreachable: the last bound is infinite")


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
