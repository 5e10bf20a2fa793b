"""Numbers for people: lengths, speeds and times in the unit that fits their magnitude.

A result of 0.57 mm is shown as ``0.57 mm``, not ``0.1 cm`` or ``5.7e-04 m``; the value
itself always stays in SI units everywhere else.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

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


# --------------------------------------------------------------------------- names


@dataclass(frozen=True)
class Quantity:
    """What a sweep axis, a row column or a metric measures, for people.

    Attributes
    ----------
    name : str
        Human name, Greek letters as such (``"tyre friction μ"``).
    unit : str
        SI unit of the stored value (``"s"``, ``"m"``, ``"-"`` for a pure number, ``""``
        for text or a mixed vector).
    """

    name: str
    unit: str


#: Sweep axes and row columns by key; metrics are named from the roster (:func:`quantity`).
QUANTITIES: dict[str, Quantity] = {
    "control_period": Quantity("control period T", "s"),
    "horizon": Quantity("horizon", "s"),
    "u1": Quantity("start speed u₁(0)", "m/s"),
    "p1": Quantity("start acceleration p₁(0)", "m/s²"),
    "speed_scale": Quantity("speed scale of the reference", "-"),
    "base": Quantity("scenario", ""),
    "initial.x": Quantity("start x₀", "m"),
    "initial.y": Quantity("start y₀", "m"),
    "initial.theta": Quantity("start heading θ₀", "rad"),
    "initial.psi": Quantity("start steering ψ₀", "rad"),
    "car.L": Quantity("wheelbase L", "m"),
    "car.M": Quantity("steering limit M", "rad"),
    "car.preset": Quantity("car", ""),
    "physics.tyre": Quantity("tyre model", ""),
    "single_track.model": Quantity("single-track model", ""),
    "physics.latency": Quantity("measurement latency", "s"),
    "physics.noise_std": Quantity("measurement noise σ (x, y in m; θ in rad)", ""),
    "physics.seed": Quantity("noise seed", ""),
    "physics.timestep": Quantity("physics time step", "s"),
    "physics.friction": Quantity("tyre friction μ", "-"),
    "physics.contact_timeconst": Quantity("tyre contact time constant τ_c", "s"),
    "physics.steer_kp": Quantity("steering servo stiffness k_p", "N m/rad"),
    "physics.steer_kv": Quantity("steering servo damping k_v", "N m s/rad"),
    "physics.drive_kv": Quantity("drive servo gain k_v", "N m s/rad"),
    "physics.drive_torque_limit": Quantity("drive torque limit", "N m"),
    "ay_over_mu_g": Quantity("peak lateral acceleration a_y / (μ g)", "-"),
    "ref_lat_accel_max": Quantity("peak lateral acceleration a_y", "m/s²"),
    "slip_ratio": Quantity("measured / predicted lateral slip (RMS)", "-"),
    "creep_pred_rms": Quantity("predicted creep a_c (τ_c − h) / 2 (RMS)", "m/s"),
    "wall_time": Quantity("wall time", "s"),
}
#: Metric name endings, longest match first: (ending, what it measures, unit).
_METRIC_WORDS = (
    ("max_error_difference", "max tracking-error difference", "m"),
    ("max_trajectory_distance", "max distance", "m"),
    ("final_trajectory_distance", "final distance", "m"),
    ("max_heading_difference", "max heading difference", "rad"),
    ("final_goal_distance", "final distance to goal", "m"),
    ("steady_error", "steady-state error", "m"),
    ("final_error", "final tracking error", "m"),
    ("rms_error", "RMS tracking error", "m"),
    ("max_error", "max tracking error", "m"),
)
#: The physics plant's own metrics and the sampling metrics, by name.
_OWN_METRICS = {
    "lateral_slip_rms": Quantity("RMS lateral slip v_y", "m/s"),
    "lateral_slip_max": Quantity("max lateral slip |v_y|", "m/s"),
    "steering_error_rms": Quantity("RMS steering error ψ − ψ_cmd", "rad"),
    "steering_error_max": Quantity("max steering error |ψ − ψ_cmd|", "rad"),
    "steering_max_abs": Quantity("max steering |ψ|", "rad"),
    "speed_error_rms": Quantity("RMS speed error", "m/s"),
    "speed_error_max": Quantity("max speed error", "m/s"),
}


def quantity(key: str) -> Quantity:
    """The human name and SI unit of sweep axis, row column or metric ``key``.

    Metrics are named after the runs and plants of :data:`carsim.roster.ROSTER`
    (``physics_steady_error`` is "MuJoCo car: steady-state error"); an unknown key is
    returned as it is, without a unit.
    """
    from carsim.roster import ROSTER, pair_prefix, pairs

    if key in QUANTITIES:
        return QUANTITIES[key]
    if key in _OWN_METRICS:
        return _OWN_METRICS[key]
    for kind in ROSTER:
        if key in kind.internal_metric_names:
            loops = " vs ".join("sampled" if r.sampled else "continuous"
                                for r in reversed(kind.runs))
            return Quantity(f"{key.split('_')[1]} distance, {kind.title}: {loops}", "m")
    for a, b in pairs(ROSTER.names()):
        prefix = pair_prefix(a.name, b.name)
        for end, words, unit in _METRIC_WORDS[:4]:
            if key == prefix + end:
                return Quantity(f"{words}, {b.title} vs {a.title}", unit)
    for run in ROSTER.runs():
        for end, words, unit in _METRIC_WORDS[4:]:
            if key == f"{run.prefix}_{end}":
                return Quantity(f"{run_title(run.label)}: {words}", unit)
    return Quantity(key, metric_unit(key) or "")


def run_title(label: str) -> str:
    """Human name of run ``label``: its plant's title, with its loop where the plant has
    several runs (``"ideal model (continuous)"``)."""
    from carsim.roster import ROSTER

    kind, run = ROSTER.plant_of(label), ROSTER.run(label)
    if len(kind.runs) == 1:
        return kind.title
    return f"{kind.title} ({'sampled' if run.sampled else 'continuous'})"


#: Display units of SI units other than lengths and speeds: (upper bound [SI], factor,
#: suffix); times below 1 s in ms.
_TIME_UNITS = ((1.0, 1e3, "ms"), (math.inf, 1.0, "s"))


def display_unit(unit: str, values: Iterable[float]) -> tuple[float, str]:
    """(factor, unit text) to show ``values`` [``unit``] on one axis: lengths, speeds and
    times in the unit that fits the largest finite magnitude (``cm``, ``mm/s``, ``ms``)."""
    table = {"m": _LENGTH_UNITS, "m/s": _SPEED_UNITS, "s": _TIME_UNITS}.get(unit)
    if table is None:
        return 1.0, unit
    finite = [abs(v) for v in values if math.isfinite(v) and v != 0.0]
    return _unit_of(max(finite), table) if finite else (1.0, unit)


def axis_label(key: str, values: Iterable[float] = ()) -> tuple[str, float]:
    """(label, factor) of an axis showing ``key``: ``"control period T [ms]"``, 1e3.

    Multiply the stored values by ``factor`` to draw them in the label's unit; a pure
    number carries ``[-]``, text and mixed vectors no unit.
    """
    q = quantity(key)
    factor, unit = display_unit(q.unit, values)
    return (f"{q.name} [{unit}]" if unit else q.name), factor


def format_value(key: str, value: object) -> str:
    """A value of sweep key or metric ``key`` as text with its unit (``5 ms``, ``μ = 0.5``
    reads ``0.5``, a base scenario file by its name)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        text = str(value)
        return text.rsplit("/", 1)[-1].removesuffix(".toml") if text.endswith(".toml") else text
    q = quantity(key)
    v = float(value)
    if q.unit == "s":
        factor, suffix = _unit_of(v, _TIME_UNITS) if v else (1.0, "s")
        return f"{v * factor:.3g} {suffix}"
    if q.unit in ("-", ""):
        return f"{v:.3g}"
    if key.startswith("initial."):  # a start pose: coordinates side by side in one unit
        return f"{v:.3g} {q.unit}"
    return format_quantity(v, q.unit)
