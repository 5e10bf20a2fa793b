"""User scenario files (TOML): schema, validation with clear errors, and loading.

A file sets any parameter a scenario script can. Every key is optional when ``base`` names
a built-in scenario to start from; otherwise ``reference``, ``initial``, ``u1``, ``horizon``
and ``gains`` are required. Example (see README for the full format)::

    name = "wide_circle"
    base = "circle"            # start from the paper's circle
    horizon = 200.0
    [reference]
    kind = "circle"
    R = 20.0
    omega = 0.02
    [gains]
    x_poles = [-0.2, -0.2, -0.2]
    y_poles = [-0.2, -0.2, -0.2]
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from carsim.controller import Gains, SingularityPolicy
from carsim.controllers import BUILTIN, DFL_KIND, ControllerSpec
from carsim.errors import CarsimError, ConfigurationError
from carsim.kinematics import CarParams, CarState
from carsim.metric_names import every_metric_name
from carsim.physics.config import BODY, CAR_BOUNDS, PHYSICAL, PhysicsConfig
from carsim.references import REFERENCES, make_reference
from carsim.roster import parse_plants
from carsim.scaling import scale_to_car
from carsim.scenario import (
    SCENARIOS,
    Scenario,
    get_scenario,
)
from carsim.vehicle.options import VEHICLE_KEYS, SingleTrackConfig
from carsim.vehicle.presets import PRESETS, preset

_NUM = (int, float)
_NUM_NAME = "a number"

# key -> (accepted python types, human description)
_TOP: dict[str, tuple[tuple[type, ...], str]] = {
    "name": ((str,), "a string"),
    "description": ((str,), "a string"),
    "base": ((str,), f"the name of a built-in scenario ({', '.join(SCENARIOS)})"),
    "horizon": (_NUM, _NUM_NAME + " of seconds > 0"),
    "control_period": (_NUM, _NUM_NAME + " of seconds > 0"),
    "u1": (_NUM, _NUM_NAME + " (initial speed, m/s, nonzero)"),
    "p1": (_NUM, _NUM_NAME + " (initial acceleration, m/s^2)"),
    "w_source": ((str,), "'integrator' or 'measured'"),
    "steady_window": (_NUM, _NUM_NAME + " of seconds"),
    "reference": ((dict,), "a table"),
    "gains": ((dict,), "a table"),
    "initial": ((dict,), "a table"),
    "car": ((dict,), "a table"),
    "policy": ((dict,), "a table"),
    "physics": ((dict,), "a table"),
    "tolerances": ((dict,), "a table of metric = upper bound"),
    "single_track": ((dict,), "a table"),
    "controller": ((dict,), "a table: kind = a built-in controller or 'module:Class', and its"
                            " parameters"),
    "scale_to_car": ((bool, *_NUM), "true (scale the base's geometry by the [car]'s wheelbase"
                                     " over the base's) or a length scale > 0"),
    "plant": ((str, list), "a plant name or a list of them (e.g. [\"kinematic\", \"physics\"])"),
}
_TABLES: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "gains": {k: ((list,), "a list of 3 numbers") for k in ("x", "y", "x_poles", "y_poles")},
    "initial": {k: (_NUM, _NUM_NAME) for k in ("x", "y", "theta", "psi")},
    "car": {**{k: (_NUM, f"{_NUM_NAME} ({b.what}, {b.unit}, in {b.text()})")
               for k, b in CAR_BOUNDS.items()},
            "preset": ((str,), f"a vehicle preset ({', '.join(PRESETS)})"),
            **{k: (_NUM, f"{_NUM_NAME} (vehicle {k}, SI units; see carsim.vehicle.params)")
               for k in VEHICLE_KEYS}},
    "single_track": {"model": ((str,), "'st' or 'std'"),
                     "mode": ((str,), "'carsim' or 'commonroad'"),
                     "steer_gain": (_NUM, _NUM_NAME + " of 1/s >= 0"),
                     "speed_gain": (_NUM, _NUM_NAME + " of 1/s >= 0")},
    "policy": {"min_speed": (_NUM, _NUM_NAME), "goal_tolerance": (_NUM, _NUM_NAME),
               "steering_margin": (_NUM, _NUM_NAME),
               "on_zero_speed": ((str,), "'raise' or 'coast'")},
    "physics": {"timestep": (_NUM, _NUM_NAME), "latency": (_NUM, _NUM_NAME),
                "seed": ((int,), "an integer"),
                "sensing": ((str,), "'shared' or 'physics_only'"),
                "noise_std": ((list,), "a list of 4 numbers (x, y, theta, psi)"),
                "tyre": ((str,), "'contact' or 'magic_formula'"),
                "tyre_preset": ((str,), "a vehicle preset name (e.g. 'paper', 'f1tenth')"),
                "tyre_relaxation": (_NUM, _NUM_NAME + " (tyre relaxation length, m, > 0)"),
                **{k: (_NUM, f"{_NUM_NAME} ({b.what}, {b.unit}, in {b.text()})")
                   for k, b in (PHYSICAL | BODY).items()}},
}


def _check_type(where: str, key: str, value: Any, spec: tuple[tuple[type, ...], str]) -> None:
    types, desc = spec
    if isinstance(value, bool) and bool not in types or not isinstance(value, types):
        raise ConfigurationError(
            f"{where}: key '{key}' must be {desc}, got {type(value).__name__} {value!r}"
        )


def _check_keys(where: str, table: dict[str, Any],
                schema: dict[str, tuple[tuple[type, ...], str]]) -> None:
    for key, value in table.items():
        if key not in schema:
            raise ConfigurationError(
                f"{where}: unknown key '{key}'; allowed keys: {', '.join(schema)}"
            )
        _check_type(where, key, value, schema[key])


def _numbers(where: str, key: str, value: list[Any], n: int) -> tuple[float, ...]:
    if len(value) != n or any(isinstance(v, bool) or not isinstance(v, _NUM) for v in value):
        raise ConfigurationError(f"{where}: '{key}' must be a list of {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _reference(where: str, table: dict[str, Any]):
    table = dict(table)
    kind = table.pop("kind", None)
    if not isinstance(kind, str):
        raise ConfigurationError(
            f"{where} [reference]: needs kind = one of {', '.join(REFERENCES)}"
        )
    return make_reference(kind, **table)


def _gains(where: str, table: dict[str, Any], base: Gains | None) -> Gains:
    _check_keys(f"{where} [gains]", table, _TABLES["gains"])
    has_c = "x" in table or "y" in table
    has_p = "x_poles" in table or "y_poles" in table
    if has_c and has_p:
        raise ConfigurationError(
            f"{where} [gains]: give coefficients (x, y) or poles (x_poles, y_poles), not both"
        )
    if has_p:
        if not ("x_poles" in table and "y_poles" in table):
            raise ConfigurationError(f"{where} [gains]: need both x_poles and y_poles")
        return Gains.from_poles(_numbers(where, "x_poles", table["x_poles"], 3),
                                _numbers(where, "y_poles", table["y_poles"], 3))
    x = _numbers(where, "x", table["x"], 3) if "x" in table else (base.x if base else None)
    y = _numbers(where, "y", table["y"], 3) if "y" in table else (base.y if base else None)
    if x is None or y is None:
        raise ConfigurationError(f"{where} [gains]: need both x and y (or x_poles, y_poles)")
    return Gains(x, y)  # type: ignore[arg-type]


#: Largest scenario file [bytes]: a scenario is a few hundred bytes; this bounds what the
#: parser and the plots' title are ever given.
MAX_FILE_BYTES = 1_000_000
#: Errors that the maths of a reference or a parameter class raise on values the schema
#: lets through (found by fuzzing: ``start = []`` TypeError, ``speed = 1e88`` scipy
#: ValueError, overflowing floats). The loader turns them into a ConfigurationError.
_VALUE_ERRORS = (TypeError, ValueError, ArithmeticError, LookupError, RecursionError)


def _car(where: str, table: dict[str, Any], fields: dict[str, Any]) -> None:
    """Apply a ``[car]`` table to the scenario's fields: ``params`` and ``vehicle``.

    ``preset`` chooses a published car (:mod:`carsim.vehicle.presets`), which sets the
    wheelbase ``L = l_f + l_r``, the controller's steering limit ``M`` (the car's smaller
    steering limit) and the vehicle of the dynamic plants; vehicle keys (``m``, ``l_f``, …)
    override its values, and ``M`` may lower the controller's limit. Without a preset or
    vehicle keys only ``L`` and ``M`` are set, as before presets existed.
    """
    name = table.get("preset")
    values = {k: float(v) for k, v in table.items() if k != "preset"}
    vehicle_keys = {k: v for k, v in values.items() if k in VEHICLE_KEYS}
    current = fields.get("params") or CarParams()
    if name is None and not vehicle_keys:
        fields["params"] = dataclasses.replace(current, **values)
        return
    if "L" in values:
        raise ConfigurationError(
            f"{where} [car]: L is the vehicle's l_f + l_r; with a preset or vehicle keys set"
            " l_f and l_r instead of L")
    base = preset(name) if name is not None else fields.get("vehicle") or preset("paper")
    vehicle = dataclasses.replace(base, **vehicle_keys) if vehicle_keys else base
    limit = min(-vehicle.delta_min, vehicle.delta_max)
    M = values.get("M", limit if name is not None else min(current.M, limit))
    if limit < M:
        raise ConfigurationError(
            f"{where} [car]: M = {M!r} rad exceeds the steering limit {limit!r} rad of the"
            f" vehicle {vehicle.name!r}; lower M")
    fields["params"] = CarParams(vehicle.L, M)
    fields["vehicle"] = vehicle


def _controller(where: str, table: dict[str, Any], base: ControllerSpec | None) -> ControllerSpec:
    """The ``[controller]`` table: ``kind`` and its parameters, merged into the base's when
    the kind is the base's (or not given)."""
    table = dict(table)
    kind = table.pop("kind", base.kind if base is not None else DFL_KIND)
    if not isinstance(kind, str):
        raise ConfigurationError(
            f"{where} [controller]: kind must be a string: one of {', '.join(BUILTIN)} or"
            f" 'module:Class', got {type(kind).__name__} {kind!r}")
    params = dict(base.params) if base is not None and base.kind == kind else {}
    params.update(table)
    try:
        return ControllerSpec(kind, tuple(params.items()))
    except ConfigurationError as exc:
        raise ConfigurationError(f"{where} {exc}") from None


def scenario_from_dict(doc: dict[str, Any], where: str = "scenario") -> Scenario:
    """Build a validated :class:`Scenario` from a parsed TOML document.

    Raises
    ------
    ConfigurationError
        For every document that does not describe a valid scenario, whatever goes wrong.
    """
    if not isinstance(doc, dict):
        raise ConfigurationError(f"{where}: a scenario is a table, got {type(doc).__name__}")
    try:
        return _scenario_from_dict(doc, where)
    except CarsimError:
        raise
    except _VALUE_ERRORS as exc:
        detail = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else "no detail"
        raise ConfigurationError(
            f"{where}: invalid value ({type(exc).__name__}: {detail}); check the numbers and"
            " lists against the README's scenario file format") from None


def _scenario_from_dict(doc: dict[str, Any], where: str) -> Scenario:
    _check_keys(where, doc, _TOP)
    base = get_scenario(doc["base"]) if "base" in doc else None
    fields: dict[str, Any] = {}
    if base is not None:
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(Scenario)}
    for key in ("name", "description", "w_source"):
        if key in doc:
            fields[key] = doc[key]
    for key in ("horizon", "control_period", "u1", "p1", "steady_window"):
        if key in doc:
            fields[key] = float(doc[key])
    if "plant" in doc:
        fields["plants"] = parse_plants(doc["plant"], f"{where}: plant")
    window = fields.get("steady_window")
    if ("steady_window" not in doc and "horizon" in doc and window is not None
            and window > fields["horizon"]):
        raise ConfigurationError(
            f"{where}: the steady window of base {doc['base']!r} ({window:g} s) is longer than"
            f" horizon = {fields['horizon']:g} s; set steady_window (at most the horizon, e.g."
            f" {fields['horizon'] / 4:g} s, the last quarter) or a longer horizon")
    fields.setdefault("name", Path(where).stem)
    fields.setdefault("description", f"user scenario from {where}")
    if "reference" in doc:
        fields["reference"] = _reference(where, doc["reference"])
    if "gains" in doc:
        fields["gains"] = _gains(where, doc["gains"], base.gains if base else None)
    designed_for = (fields.get("params") or CarParams(), fields.get("vehicle"))
    if "car" in doc:
        _check_keys(f"{where} [car]", doc["car"], _TABLES["car"])
        _car(where, doc["car"], fields)
    for table, cls, target in (("initial", CarState, "initial"),
                               ("policy", SingularityPolicy, "policy"),
                               ("physics", PhysicsConfig, "physics"),
                               ("single_track", SingleTrackConfig, "single_track")):
        if table not in doc:
            continue
        _check_keys(f"{where} [{table}]", doc[table], _TABLES[table])
        values = dict(doc[table])
        if table == "physics" and "noise_std" in values:
            values["noise_std"] = _numbers(where, "noise_std", values["noise_std"], 4)
        if table == "physics":
            values = {k: float(v) if k in PHYSICAL or k in BODY else v
                      for k, v in values.items()}
        current = fields.get(target)
        if current is not None:
            fields[target] = dataclasses.replace(current, **values)
        else:
            try:
                fields[target] = cls(**values)
            except TypeError as exc:
                names = [f.name for f in dataclasses.fields(cls)]
                raise ConfigurationError(
                    f"{where} [{table}]: needs keys {', '.join(names)} ({exc})"
                ) from None
    if "controller" in doc:
        fields["control"] = _controller(where, doc["controller"], fields.get("control"))
    if "tolerances" in doc:  # extends (and may tighten or loosen) the base's checks
        tol = dict(fields.get("tolerances", {}))
        known = every_metric_name()  # the plant choice is checked at run time
        for key, value in doc["tolerances"].items():
            if key not in known:
                raise ConfigurationError(
                    f"{where} [tolerances]: unknown key '{key}'; allowed keys (metric"
                    f" names): {', '.join(sorted(known))}")
            _check_type(f"{where} [tolerances]", key, value, (_NUM, _NUM_NAME))
            if not math.isfinite(value) or value < 0:
                raise ConfigurationError(
                    f"{where} [tolerances]: '{key}' = {value!r} must be a finite number >= 0"
                )
            tol[key] = float(value)
        fields["tolerances"] = tol
    missing = [k for k in ("reference", "gains", "initial", "u1", "horizon") if k not in fields]
    if missing:
        raise ConfigurationError(
            f"{where}: missing {', '.join(missing)}; set them or start from a built-in"
            f" scenario with base = one of {', '.join(SCENARIOS)}"
        )
    scale = doc.get("scale_to_car", False)
    if scale is False:
        return Scenario(**fields)
    car = (fields.get("params") or CarParams(), fields.get("vehicle"))
    fields["params"], fields["vehicle"] = designed_for
    return scale_to_car(Scenario(**fields), *car, length=None if scale is True else scale)


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's document (UTF-8, at most :data:`MAX_FILE_BYTES`); errors name ``what``."""
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ConfigurationError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigurationError(f"{what} {path} is a folder; give a .toml file") from None
    except OSError as exc:
        raise ConfigurationError(f"{what} {path}: cannot read it: {exc.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigurationError(f"{what} {path}: larger than {MAX_FILE_BYTES} bytes; a sweep"
                                 " or scenario file is a few kB")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"{what} {path}: not UTF-8 text (byte {exc.start}); TOML"
                                 " files are UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{what} {path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigurationError(f"{what} {path}: arrays or tables nested too deeply") from None


def load_scenario_file(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file (UTF-8, at most :data:`MAX_FILE_BYTES`)."""
    path = Path(path)
    return scenario_from_dict(read_toml(path, "scenario file"), str(path))


def scenario_from_toml(text: str, where: str = "scenario") -> Scenario:
    """Parse TOML ``text`` and build the validated scenario it describes."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigurationError(f"{where}: arrays or tables nested too deeply") from None
    return scenario_from_dict(doc, where)


def resolve_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a scenario file by path (``*.toml``)."""
    if "\0" in name_or_path:
        raise ConfigurationError(f"scenario {name_or_path!r}: contains a NUL character")
    path = Path(name_or_path)
    if name_or_path.endswith(".toml") or path.is_file() or path.is_dir():
        return load_scenario_file(name_or_path)
    return get_scenario(name_or_path)
