"""Sweep files (TOML): parsing and validation (the points are resolved by carsim.sweep.resolve).

A sweep names a base scenario and axes over any scenario key; every point becomes a
scenario document ``{"base": ..., <overrides>}`` read by the one scenario loader
(:func:`carsim.scenario_file.scenario_from_dict`), so every key a scenario file accepts is
sweepable and validated in one place. Example::

    name = "latency_noise"
    base = "lane_change"            # a built-in scenario, or a scenario file (*.toml)
    plant = ["kinematic", "physics"]  # plant names (carsim.roster), or "both"
    mode = "grid"                   # grid | random | lhs | boundary  (random/lhs need samples)

    [set]                           # fixed overrides of every run
    horizon = 5.0

    [axes]
    "physics.latency" = {linspace = [0.0, 0.1, 11]}           # start, stop, count
    "physics.noise_std" = {logspace = [1e-4, 1e-2, 5], vector = [1, 1, 1, 0]}
    speed_scale = [0.5, 1.0, 2.0]   # replay the reference faster (see timescale.py)

    [start_poses]                   # a start-pose grid: initial.x, initial.y, initial.theta
    x = {linspace = [-1, 1, 5]}
    theta = [0.0, 0.3]
    relative = true                 # offsets from the base's initial pose

Value forms of an axis: a list; ``{values = [...]}``; ``{linspace = [a, b, n]}``;
``{logspace = [a, b, n]}`` (n values from a to b, evenly spaced in log; a, b > 0);
``{range = [a, b], log = false}`` (random/lhs only). ``vector = [c0, c1, ...]`` turns each
scalar value v into the list ``[v*c0, v*c1, ...]`` (e.g. one noise level for x, y, theta).
Errors (unknown keys, empty axes, invalid combinations, a point that is not a valid
scenario) are raised as :class:`~carsim.errors.ConfigurationError` before anything runs.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from carsim.errors import ConfigurationError
from carsim.metric_names import every_metric_name
from carsim.outputs import check_report_name
from carsim.roster import DEFAULT_PLANTS, ROSTER, parse_plants, plant_key
from carsim.scenario import SCENARIOS, Scenario
from carsim.scenario_file import read_toml, scenario_from_dict
from carsim.sweep.boundary import SearchSpec, parse_predicate, parse_search

MODES = ("grid", "random", "lhs", "boundary")
PLOTS = ("panels", "overlay", "lines")
#: Sweep keys that are not scenario keys; applied after the scenario is resolved.
SPEED_KEY = "speed_scale"
#: Default distance to the goal (or final tracking error) under which a run converged [m]:
#: the paper's parking tolerance of 1 cm.
DEFAULT_CONVERGE_TOL = 0.01
#: Upper bound on the number of runs of one sweep (a typo in a count should not queue 1e9).
MAX_RUNS = 200_000
#: Numbers of a stored row besides the metrics, drawable as ``metrics = [...]`` too
#: (:func:`carsim.sweep.runrow.run_row`; ``tests/test_sweep_checks.py`` holds them to a real row).
ROW_NUMBERS = ("ref_speed_max", "ref_lat_accel_max", "ay_over_mu_g", "mu", "tau_c",
               "physics_steps", "wall_time", "cpu_time", "error_time")
#: Longest sweep description [characters].
MAX_DESCRIPTION = 2_000
#: Scenario keys that label a run without changing it: the sweep names each run itself.
_LABEL_KEYS = ("name", "description")

_TOP = {
    "name": "a string", "description": "a string",
    "base": f"a built-in scenario ({', '.join(SCENARIOS)}) or a scenario file path",
    "plant": f"a plant name or a list of them ({', '.join(ROSTER.names())}; 'both')",
    "mode": f"one of {', '.join(MODES)}",
    "predicate": ("with mode = 'boundary': a table {metric = NAME, below = X} (or above = X),"
                  " or {outcome = PLANT, equals = OUTCOME}"),
    "boundary": "with mode = 'boundary': a table with axes = [...] and resolution = {...}",
    "samples": "a positive integer (random/lhs)", "seed": "an integer",
    "scale_horizon": "true or false",
    "scale_gains": "true or false (poles times speed_scale: the design for the faster run)",
    "converge_tol": "a number of metres > 0",
    "metrics": "a list of metric names to plot",
    "plot": ("'panels' (one per metric), 'overlay' (all metrics on one axes, 1-D) or"
             " 'lines' (2-D and more: also one line per combination of the other axes)"),
    "set": "a table of fixed overrides",
    "axes": "a table of axes", "start_poses": "a table with x, y, theta (and relative)",
}
_VALUE_FORMS = ("values", "linspace", "logspace", "range", "log", "vector")
_START_KEYS = {"x": "initial.x", "y": "initial.y", "theta": "initial.theta"}


@dataclass(frozen=True)
class Axis:
    """One swept key.

    Attributes
    ----------
    key : str
        Dotted scenario key (``"physics.latency"``) or ``"speed_scale"``.
    values : tuple or None
        Discrete values (grid points; random/lhs pick among them); None for a range.
    bounds : (float, float) or None
        Continuous interval for random/lhs sampling (from linspace/logspace/range).
    log : bool
        Sample the interval uniformly in log.
    vector : tuple of float or None
        Each value v resolves to ``[v * c for c in vector]``.
    offset : float or None
        Added to each value (start poses relative to the base's initial pose).
    """

    key: str
    values: tuple[Any, ...] | None
    bounds: tuple[float, float] | None = None
    log: bool = False
    vector: tuple[float, ...] | None = None
    offset: float | None = None

    def resolve(self, value: Any) -> Any:
        """The scenario value of coordinate ``value``."""
        if self.offset is not None:
            value = float(value) + self.offset
        if self.vector is not None:
            return [float(value) * c for c in self.vector]
        return value


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its coordinates and its resolved scenario."""

    index: int
    coords: dict[str, Any]
    scenario: Scenario


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep file."""

    name: str
    description: str
    path: Path | None
    base: str
    plant: str  # canonical plant choice (carsim.roster.plant_key): part of every run key
    mode: str
    samples: int | None
    seed: int
    scale_horizon: bool
    converge_tol: float
    metrics: tuple[str, ...]
    plot: str
    fixed: dict[str, Any]
    axes: tuple[Axis, ...]
    start_pose: bool
    base_doc: dict[str, Any] = field(repr=False)
    #: Scenario documents of the values of a ``base`` axis, by value.
    base_docs: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    #: With ``speed_scale``: the error poles times the scale too (the paper's design
    #: procedure for the faster manoeuvre), instead of the base's gains held.
    scale_gains: bool = False
    #: ``mode = "boundary"``: the predicate, the searched axes and their resolutions.
    search: SearchSpec | None = None

    @property
    def plants(self) -> tuple[str, ...]:
        """The plant names of :attr:`plant`, in roster order."""
        return parse_plants(self.plant)

    @property
    def axis_keys(self) -> list[str]:
        return [a.key for a in self.axes]

    def coordinates(self) -> list[dict[str, Any]]:
        """The coordinates of every point, in run order."""
        if self.mode in ("grid", "boundary"):  # a boundary search's coarse grid
            grid: list[tuple[Any, ...]] = []
            for a in self.axes:
                if a.values is None:
                    raise ConfigurationError(
                        f"sweep {self.name!r}: axis {a.key!r} is a range without a count; a"
                        " grid needs values")
                grid.append(a.values)
            combos = itertools.product(*grid)
            return [dict(zip(self.axis_keys, c, strict=True)) for c in combos]
        if self.samples is None:
            raise ConfigurationError(
                f"sweep {self.name!r}: mode = {self.mode!r} needs samples = N")
        n = self.samples
        rng = np.random.default_rng(self.seed)
        cols: dict[str, list[Any]] = {}
        for axis in self.axes:
            strata = rng.permutation(n) if self.mode == "lhs" else np.zeros(n)
            u = (strata + rng.random(n)) / (n if self.mode == "lhs" else 1)
            cols[axis.key] = [_pick(axis, float(v)) for v in u]
        return [{k: cols[k][i] for k in self.axis_keys} for i in range(n)]

    def where(self) -> str:
        """How messages name this sweep: its file, or its name."""
        return str(self.path) if self.path is not None else f"sweep {self.name!r}"


def _pick(axis: Axis, u: float) -> Any:
    """The value at quantile ``u`` in [0, 1) of an axis (discrete or continuous)."""
    if axis.bounds is None:
        vals = axis.values or ()
        return vals[min(int(u * len(vals)), len(vals) - 1)]
    a, b = axis.bounds
    if axis.log:
        return float(math.exp(math.log(a) + u * (math.log(b) - math.log(a))))
    return float(a + u * (b - a))


def format_coords(coords: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in coords.items())


# --------------------------------------------------------------------------- parsing


def finite_number(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigurationError(f"{where}: {v!r} must be a finite number")
    return float(v)


def _count(where: str, v: Any) -> int:
    """A count of values or samples: checked before anything of that size is made."""
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigurationError(f"{where}: the count {v!r} must be an integer >= 1")
    if v > MAX_RUNS:
        raise ConfigurationError(f"{where}: the count {v} is more than {MAX_RUNS}, the most runs"
                                 " of a sweep; check the count")
    return v


def _triple(where: str, form: str, v: Any) -> tuple[float, float, int]:
    if not isinstance(v, list) or len(v) != 3:
        raise ConfigurationError(f"{where}: {form} needs [start, stop, count], got {v!r}")
    return finite_number(where, v[0]), finite_number(where, v[1]), _count(f"{where} {form}", v[2])


def parse_axis(key: str, spec: Any, where: str, offset: float | None = None) -> Axis:
    """An :class:`Axis` from its TOML value (see the module docstring for the forms)."""
    w = f"{where} axis {key!r}"
    vector: tuple[float, ...] | None = None
    log = False
    bounds: tuple[float, float] | None = None
    if isinstance(spec, list):
        values: tuple[Any, ...] | None = tuple(spec)
    elif isinstance(spec, dict):
        unknown = [k for k in spec if k not in _VALUE_FORMS]
        if unknown:
            raise ConfigurationError(
                f"{w}: unknown key(s) {', '.join(map(repr, unknown))}; use one of"
                f" {', '.join(_VALUE_FORMS)}")
        forms = [k for k in ("values", "linspace", "logspace", "range") if k in spec]
        if len(forms) != 1:
            raise ConfigurationError(
                f"{w}: give exactly one of values, linspace, logspace, range (got"
                f" {', '.join(forms) or 'none'})")
        form = forms[0]
        raw = spec[form]
        if "log" in spec and form != "range":
            raise ConfigurationError(f"{w}: 'log' goes with range only (logspace is log)")
        if form == "values":
            if not isinstance(raw, list):
                raise ConfigurationError(f"{w}: values must be a list, got {raw!r}")
            values = tuple(raw)
        elif form == "linspace":
            a, b, n = _triple(w, form, raw)
            values = tuple(float(v) for v in np.linspace(a, b, n))
            bounds = (a, b)
        elif form == "logspace":
            a, b, n = _triple(w, form, raw)
            if a <= 0 or b <= 0:
                raise ConfigurationError(
                    f"{w}: logspace runs from a to b > 0 (the values, not exponents), got"
                    f" {raw!r}")
            values = tuple(float(v) for v in np.geomspace(a, b, n))
            bounds, log = (a, b), True
        else:
            if not isinstance(raw, list) or len(raw) != 2:
                raise ConfigurationError(f"{w}: range needs [low, high], got {raw!r}")
            bounds = (finite_number(w, raw[0]), finite_number(w, raw[1]))
            log = bool(spec.get("log", False))
            if not isinstance(spec.get("log", False), bool):
                raise ConfigurationError(f"{w}: log must be true or false")
            if log and min(bounds) <= 0:
                raise ConfigurationError(f"{w}: a log range needs bounds > 0, got {raw!r}")
            values = None
        if "vector" in spec:
            vec = spec["vector"]
            if not isinstance(vec, list) or not vec:
                raise ConfigurationError(f"{w}: vector must be a non-empty list of numbers")
            vector = tuple(finite_number(w, c) for c in vec)
    else:
        raise ConfigurationError(
            f"{w}: {spec!r} is a single value; an axis needs a list or a table (values,"
            " linspace, logspace, range). Put fixed values under [set].")
    if values is not None and not values:
        raise ConfigurationError(f"{w}: has no values")
    if (vector is not None or offset is not None) and values is not None:
        for v in values:
            finite_number(f"{w} (a scalar per value with vector/relative)", v)
    return Axis(key, values, bounds, log, vector, offset)


def _flatten(where: str, table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"physics": {"latency": 0.01}}`` -> ``{"physics.latency": 0.01}`` (dotted keys kept)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not prefix and k not in ("tolerances",):
            for sub, value in _flatten(where, v, f"{key}.").items():
                _add_once(out, sub, value, f"{where} [set]")
        else:
            _add_once(out, key, v, f"{where} [set]")
    return out


def _add_once(out: dict[str, Any], key: str, value: Any, where: str) -> None:
    """``out[key] = value``, refusing a key given twice (dotted and as a table) or nested in
    another one (``physics`` and ``physics.latency``)."""
    clash = [k for k in out if k == key or k.startswith(f"{key}.") or key.startswith(f"{k}.")]
    if clash:
        raise ConfigurationError(
            f"{where}: {key!r} is given twice (as {clash[0]!r} too: written once dotted and"
            " once in a table?); keep one")
    out[key] = value


def _axes_table(where: str, table: dict[str, Any]) -> dict[str, Any]:
    """Axes by dotted key, whether written ``"physics.latency" = ...`` or ``[axes.physics]``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        is_value_table = isinstance(v, dict) and any(f in v for f in _VALUE_FORMS)
        if isinstance(v, dict) and not is_value_table and "." not in k:
            for sub, spec in v.items():
                _add_once(out, f"{k}.{sub}", spec, f"{where} [axes]")
        else:
            _add_once(out, k, v, f"{where} [axes]")
    return out


def load_base_doc(base: str, relative_to: Path | None) -> dict[str, Any]:
    """The base as a scenario document: ``{"base": name}`` or a scenario file's contents."""
    if base in SCENARIOS:
        return {"base": base}
    path = Path(base)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if not path.is_file():
        raise ConfigurationError(
            f"base {base!r} is neither a built-in scenario ({', '.join(SCENARIOS)}) nor a"
            f" scenario file ({path} does not exist)")
    return read_toml(path, "base scenario file")


def parse_sweep(doc: dict[str, Any], path: Path | None = None) -> SweepSpec:
    """Validate a parsed sweep document into a :class:`SweepSpec` (no scenario resolved)."""
    where = str(path) if path is not None else "sweep"
    for key in doc:
        if key not in _TOP:
            raise ConfigurationError(
                f"{where}: unknown key {key!r}; allowed keys: {', '.join(_TOP)}")

    def typed(key: str, types: tuple[type, ...], default: Any) -> Any:
        v = doc.get(key, default)
        if isinstance(v, bool) and bool not in types or not isinstance(v, types):
            raise ConfigurationError(f"{where}: {key} must be {_TOP[key]}, got {v!r}")
        return v

    name = check_report_name(typed("name", (str,), path.stem if path is not None else "sweep"),
                             f"{where}: name")
    description = typed("description", (str,), "")
    if len(description) > MAX_DESCRIPTION:
        raise ConfigurationError(f"{where}: the description is {len(description)} characters"
                                 f" long; at most {MAX_DESCRIPTION} (it heads the summary)")
    raw_axes = _axes_table(where, typed("axes", (dict,), {}))
    if "base" not in doc and "base" not in raw_axes:
        raise ConfigurationError(
            f"{where}: needs base = a built-in scenario ({', '.join(SCENARIOS)}) or a"
            " scenario file (or a base axis: several of them)")
    if "base" in doc and "base" in raw_axes:
        raise ConfigurationError(f"{where}: base is both set and swept; keep one")
    base_axis = raw_axes.get("base")
    if base_axis is not None and (not isinstance(base_axis, list) or not base_axis
                                  or not all(isinstance(b, str) for b in base_axis)):
        raise ConfigurationError(
            f"{where}: axis 'base' must be a non-empty list of scenario names or files")
    base = typed("base", (str,), "") if "base" in doc or base_axis is None else base_axis[0]
    plant = plant_key(parse_plants(typed("plant", (str, list), list(DEFAULT_PLANTS)),
                                   f"{where}: plant"))
    mode = typed("mode", (str,), "grid")
    if mode not in MODES:
        raise ConfigurationError(f"{where}: mode = {mode!r}; choose one of {', '.join(MODES)}")
    raw_samples = doc.get("samples")
    if mode != "boundary" and ("predicate" in doc or "boundary" in doc):
        raise ConfigurationError(f"{where}: predicate and [boundary] go with mode = 'boundary'")
    if mode in ("grid", "boundary") and raw_samples is not None:
        raise ConfigurationError(
            f"{where}: samples = {raw_samples!r} goes with mode = 'random' or 'lhs'; a grid"
            " runs every combination of its axes")
    samples: int | None = None
    if mode not in ("grid", "boundary"):
        if raw_samples is None:
            raise ConfigurationError(f"{where}: mode = {mode!r} needs samples = N")
        samples = _count(f"{where}: samples", raw_samples)
    seed = typed("seed", (int,), 0)
    if seed < 0:
        raise ConfigurationError(f"{where}: seed = {seed} must be an integer >= 0")
    scale_horizon = typed("scale_horizon", (bool,), False)
    scale_gains = typed("scale_gains", (bool,), False)
    converge_tol = finite_number(f"{where}: converge_tol",
                        typed("converge_tol", (int, float), DEFAULT_CONVERGE_TOL))
    if converge_tol <= 0:
        raise ConfigurationError(f"{where}: converge_tol = {converge_tol} must be > 0")
    metrics = typed("metrics", (list,), [])
    if not all(isinstance(m, str) for m in metrics):
        raise ConfigurationError(f"{where}: metrics must be a list of metric names")
    known = every_metric_name(has_goal=True) | set(ROW_NUMBERS)
    unknown = [m for m in metrics if m not in known]
    if unknown:
        raise ConfigurationError(
            f"{where}: unknown metric(s) {', '.join(map(repr, unknown))} in metrics = [...];"
            f" known: {', '.join(sorted(known))}")
    dup_metrics = sorted({m for m in metrics if metrics.count(m) > 1})
    if dup_metrics:
        raise ConfigurationError(f"{where}: metric(s) {', '.join(dup_metrics)} listed twice")

    plot = typed("plot", (str,), "panels")
    if plot not in PLOTS:
        raise ConfigurationError(f"{where}: plot = {plot!r}; choose one of {', '.join(PLOTS)}")
    fixed = _flatten(where, typed("set", (dict,), {}))
    if "base" in fixed:
        raise ConfigurationError(
            f"{where} [set]: base is not a scenario key; write base = ... at the top of the"
            " file (or a base axis: several bases)")
    for table, keys_given in (("[set]", fixed), ("[axes]", raw_axes)):
        labels = [k for k in keys_given if k in _LABEL_KEYS]
        if labels:
            raise ConfigurationError(
                f"{where} {table}: {labels[0]!r} labels a run, it does not change it; the"
                f" sweep names its runs itself ('{name}#N'). Set the sweep's own name and"
                " description at the top of the file, and sweep a parameter instead")
    axes = [parse_axis(k, v, where) for k, v in raw_axes.items()]
    here = path.parent if path is not None else None
    base_doc = load_base_doc(base, here)
    base_docs = {b: load_base_doc(b, here) for b in (base_axis or ())}

    start = typed("start_poses", (dict,), None) if "start_poses" in doc else None
    if start is not None:
        unknown = [k for k in start if k not in (*_START_KEYS, "relative")]
        if unknown:
            raise ConfigurationError(
                f"{where} [start_poses]: unknown key(s) {', '.join(map(repr, unknown))};"
                " use x, y, theta, relative")
        relative = start.get("relative", False)
        if not isinstance(relative, bool):
            raise ConfigurationError(f"{where} [start_poses]: relative must be true or false")
        if not any(k in start for k in _START_KEYS):
            raise ConfigurationError(f"{where} [start_poses]: give at least one of x, y, theta")
        initial = None
        if relative:  # offsets from the initial pose of the base with [set] applied
            start_doc = copy.deepcopy(base_doc)
            for key, v in fixed.items():
                if key != SPEED_KEY:
                    set_path(start_doc, key, copy.deepcopy(v), where)
            initial = scenario_from_dict(start_doc, f"{where} base").initial
        for short, key in _START_KEYS.items():
            if short in start:
                off = getattr(initial, short) if initial is not None else None
                axes.append(parse_axis(key, start[short], f"{where} [start_poses]", off))

    if not axes:
        raise ConfigurationError(
            f"{where}: no axes; add an [axes] table (e.g. \"physics.latency\" = [0, 0.01])"
            " or [start_poses]")
    keys = [a.key for a in axes]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ConfigurationError(f"{where}: key(s) {', '.join(dup)} swept twice (axes and"
                                 " start_poses?)")
    both = sorted(set(keys) & set(fixed))
    if both:
        raise ConfigurationError(
            f"{where}: key(s) {', '.join(both)} both fixed under [set] and swept; keep one")
    for a in axes:
        if mode in ("grid", "boundary") and a.values is None:
            raise ConfigurationError(
                f"{where}: axis {a.key!r} is a range without a count; a grid needs values"
                " (use linspace/logspace, or mode = 'random'/'lhs')")
        if a.key == SPEED_KEY:
            for v in a.values or a.bounds or ():
                if finite_number(f"{where} axis speed_scale", v) <= 0:
                    raise ConfigurationError(f"{where}: speed_scale {v!r} must be > 0")
    if SPEED_KEY in fixed and finite_number(f"{where} [set] speed_scale", fixed[SPEED_KEY]) <= 0:
        raise ConfigurationError(f"{where}: speed_scale must be > 0")
    n = (math.prod(len(a.values or ()) for a in axes) if samples is None else samples)
    if n > MAX_RUNS:
        raise ConfigurationError(f"{where}: {n} runs is more than {MAX_RUNS}; check the counts")
    search = None
    if mode == "boundary":
        if "predicate" not in doc:
            raise ConfigurationError(
                f"{where}: mode = 'boundary' needs predicate = {{metric ="
                ' "max_trajectory_distance", below = 0.02} (or {outcome = "physics",'
                ' equals = "converged"})')
        predicate = parse_predicate(doc["predicate"], where, known)
        search = parse_search(doc.get("boundary"), where, axes, predicate)
    return SweepSpec(name, description, path, base, plant, mode, samples, seed,
                     scale_horizon, converge_tol, tuple(metrics), plot, fixed, tuple(axes),
                     start is not None, base_doc, base_docs, scale_gains=scale_gains,
                     search=search)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (its points: :func:`carsim.sweep.resolve.points`)."""
    path = Path(path)
    return parse_sweep(read_toml(path, "sweep file"), path)


def set_path(doc: dict[str, Any], key: str, value: Any, where: str) -> None:
    parts = key.split(".")
    if len(parts) > 2 or not all(parts):
        raise ConfigurationError(
            f"{where}: key {key!r} must be 'name' or 'table.name' (e.g. physics.latency)")
    if len(parts) == 1:
        doc[key] = value
        return
    table = doc.setdefault(parts[0], {})
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: {parts[0]!r} is not a table, cannot set {key!r}")
    table[parts[1]] = value
