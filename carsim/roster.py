"""The plants carsim can run, and the kinds of run each gives: the one place that names them.

A *plant* is a car the controller can drive (the ideal kinematic model, the MuJoCo car, …);
a plant gives one or more *runs*: the kinematic plant is run in continuous time (the paper)
and in the same sampled-data loop as the other plants, so that a comparison between plants
never books sampling as plant error. Everything that used to match plant labels (the
experiment, the report, the CSV names, the plots, the memory estimate, the metric names, the
sweeps and the CLI) iterates :data:`ROSTER` instead, so a new plant is one module (its
:class:`~carsim.plant.Plant`) plus one :class:`PlantKind` here (or :func:`register`).

Behaviour is named by import path (``"module:attribute"``) and imported only when a run needs
it, so this module imports nothing heavy and every layer can read it.

Comparisons: each pair of chosen plants is compared through their *compared runs* (the
sampled run of each), with :func:`pair_metric_names`; the kinematic–MuJoCo pair keeps its
historical unprefixed names (``max_trajectory_distance``, …) so that reports and stored
sweeps read the same.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from carsim.errors import ConfigurationError

#: Plant-choice aliases: ``both`` is the kinematic model and the MuJoCo car.
ALIASES: dict[str, tuple[str, ...]] = {"both": ("kinematic", "physics")}
#: The plant choice when none is given.
DEFAULT_PLANTS: tuple[str, ...] = ALIASES["both"]
#: Names of the agreement metrics of a pair of plants (suffixes after the pair's prefix).
PAIR_METRICS: tuple[str, ...] = ("max_error_difference", "max_trajectory_distance",
                                 "final_trajectory_distance", "max_heading_difference")
#: Tracking metrics of every run, after the run's metric prefix.
TRACKING_METRICS: tuple[str, ...] = ("rms_error", "max_error", "final_error", "steady_error")
#: Tracking metric of a run whose reference has a goal.
GOAL_METRIC = "final_goal_distance"


@dataclass(frozen=True)
class RunKind:
    """One kind of logged run.

    Attributes
    ----------
    label : str
        Run label: key of ``RunResult.runs``, ``Trajectory.label``, ``Failure.plant``.
    prefix : str
        Prefix of its tracking metrics (``{prefix}_rms_error``, …).
    csv_name : str
        File name of its log in the report folder.
    style : dict
        Matplotlib line style (with its legend ``label``) in every figure.
    bytes_per_sample : int
        Upper bound of its peak memory per logged sample [bytes] (``carsim.preflight``;
        measured by ``benchmarks/memory_per_sample.py``).
    sampled : bool
        True: the sampled-data loop through the plant's factory; False: the continuous-time
        ideal loop (``carsim.simulate.run_continuous``).
    compiled : bool
        Whether the compiled loop (``carsim.fast``) can run it (it falls back to the Python
        loop, with its reason, where it cannot).
    """

    label: str
    prefix: str
    csv_name: str
    style: dict[str, Any]
    bytes_per_sample: int
    sampled: bool = True
    compiled: bool = False


@dataclass(frozen=True)
class PlantKind:
    """One plant: how to build it, which runs it gives, what it adds to a report.

    Attributes
    ----------
    name : str
        Plant name (``--plant``, ``plant = [...]``, sweep rows' ``outcome_{name}``).
    title : str
        Human name in pictures and summaries (``"MuJoCo car"``).
    runs : tuple of RunKind
        Its runs, in the order they run; the last sampled one is its compared run.
    factory : str or callable
        ``Scenario -> Plant`` (an import path ``"module:function"`` or the callable): builds
        the plant of its sampled runs; built before any run of the scenario, so that a car
        that cannot be built fails at once.
    config_table : str or None
        The scenario table that configures it (``[physics]``), None if none.
    own_metrics : str or callable or None
        ``(Trajectory, Scenario) -> list[Metric]`` of its compared run (e.g. slip, actuator
        tracking, the creep budget).
    own_metric_names : tuple of str
        The names ``own_metrics`` returns (what a tolerance may name before a run).
    internal_metrics : str or callable or None
        ``(*runs) -> list[Metric]`` comparing its own runs, given in the order of ``runs``
        once all of them completed (sampled vs continuous ideal loop).
    internal_metric_names : tuple of str
        The names ``internal_metrics`` returns.
    video : bool
        Whether its compared run can be rendered (it has the simulator state to pose).
    """

    name: str
    title: str
    runs: tuple[RunKind, ...]
    factory: str | Callable[..., Any]
    config_table: str | None = None
    own_metrics: str | Callable[..., Any] | None = None
    own_metric_names: tuple[str, ...] = ()
    internal_metrics: str | Callable[..., Any] | None = None
    internal_metric_names: tuple[str, ...] = ()
    video: bool = False

    @property
    def compared(self) -> RunKind:
        """The run compared with other plants: its last sampled-data run."""
        return [r for r in self.runs if r.sampled][-1]


def resolve(target: str | Callable[..., Any]) -> Callable[..., Any]:
    """The callable an import path ``"module:attribute"`` names (a callable is returned)."""
    if callable(target):
        return target
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)  # type: ignore[no-any-return]


KINEMATIC = PlantKind(
    name="kinematic",
    title="ideal model",
    runs=(
        RunKind("kinematic-continuous", "continuous", "continuous.csv",
                # The runs agree to the millimetre: a wide pale line under a dashed one under
                # a thin one keeps all three visible where they overlap.
                {"color": "#1f77b4", "lw": 4.0, "alpha": 0.35,
                 "label": "ideal model (continuous)"},
                bytes_per_sample=1_000, sampled=False),
        RunKind("kinematic-sampled", "kinematic", "kinematic.csv",
                {"color": "#2ca02c", "lw": 1.6, "ls": "--",
                 "label": "ideal model (sampled, same loop as physics)"},
                bytes_per_sample=1_000, compiled=True),
    ),
    factory="carsim.experiment:make_kinematic_plant",
    internal_metrics="carsim.metrics:sampling_metrics_of",
    internal_metric_names=("sampling_max_distance", "sampling_final_distance"),
)

PHYSICS = PlantKind(
    name="physics",
    title="MuJoCo car",
    runs=(RunKind("physics", "physics", "physics.csv",
                  {"color": "#d62728", "lw": 0.9, "label": "MuJoCo car"},
                  bytes_per_sample=3_500, compiled=True),),
    factory="carsim.experiment:make_physics_plant",
    config_table="physics",
    own_metrics="carsim.metrics:physics_metrics",
    own_metric_names=("lateral_slip_rms", "lateral_slip_max", "steering_error_rms",
                      "steering_error_max", "steering_max_abs", "speed_error_rms",
                      "speed_error_max", "creep_pred_max", "creep_pred_rms",
                      "car_lat_accel_max", "slip_ratio"),
    video=True,
)


SINGLE_TRACK = PlantKind(
    name="single_track",
    title="single-track car",
    runs=(RunKind("single_track", "single_track", "single_track.csv",
                  {"color": "#ff7f0e", "lw": 1.2, "ls": "-.", "label": "single-track car"},
                  bytes_per_sample=1_500),),
    factory="carsim.experiment:make_single_track_plant",
    config_table="single_track",
    own_metrics="carsim.metrics:single_track_metrics",
    own_metric_names=("single_track_sideslip_max", "single_track_lateral_acceleration_max",
                      "single_track_steering_rate_limited_time",
                      "single_track_steering_angle_limited_time",
                      "single_track_acceleration_limited_time",
                      "single_track_steering_rate_excess_max"),
)


@dataclass
class Roster:
    """The registered plants, in their canonical order (the order they run and compare)."""

    plants: dict[str, PlantKind] = field(default_factory=dict)

    def add(self, kind: PlantKind) -> None:
        """Register ``kind``; its name and run labels must be new."""
        if kind.name in self.plants or kind.name in ALIASES:
            raise ConfigurationError(f"a plant named {kind.name!r} is already registered")
        labels = {r.label for p in self.plants.values() for r in p.runs}
        clash = [r.label for r in kind.runs if r.label in labels]
        if clash or not kind.runs or not any(r.sampled for r in kind.runs):
            raise ConfigurationError(
                f"plant {kind.name!r}: needs at least one sampled run and new run labels"
                f"{' (taken: ' + ', '.join(clash) + ')' if clash else ''}")
        self.plants[kind.name] = kind

    def remove(self, name: str) -> None:
        """Unregister plant ``name`` (tests that register a toy plant)."""
        del self.plants[name]

    def __getitem__(self, name: str) -> PlantKind:
        return self.plants[name]

    def __iter__(self) -> Any:
        return iter(self.plants.values())

    def names(self) -> tuple[str, ...]:
        """Plant names in canonical order."""
        return tuple(self.plants)

    def runs(self, plants: Iterable[str] | None = None) -> tuple[RunKind, ...]:
        """Every run of ``plants`` (default: all), in canonical order."""
        chosen = set(self.names() if plants is None else plants)
        return tuple(r for p in self if p.name in chosen for r in p.runs)

    def run(self, label: str) -> RunKind:
        """The run kind of ``label``."""
        for r in self.runs():
            if r.label == label:
                return r
        raise KeyError(label)

    def plant_of(self, label: str) -> PlantKind:
        """The plant whose run ``label`` is."""
        for p in self:
            if any(r.label == label for r in p.runs):
                return p
        raise KeyError(label)


#: The plants carsim knows. Tests and extensions add theirs with :func:`register`.
ROSTER = Roster()
ROSTER.add(KINEMATIC)
ROSTER.add(PHYSICS)
ROSTER.add(SINGLE_TRACK)


def register(kind: PlantKind) -> None:
    """Add a plant to :data:`ROSTER` (after the built-in ones)."""
    ROSTER.add(kind)


PlantChoice = str | Sequence[str]


def parse_plants(choice: PlantChoice, where: str = "plant") -> tuple[str, ...]:
    """The plant names of a choice, in canonical order.

    Parameters
    ----------
    choice : str or sequence of str
        A plant name, an alias (``"both"``), a comma-separated list
        (``"kinematic,physics"``) or a list of these.
    where : str
        What is being parsed, for the error message (``"--plant"``).

    Raises
    ------
    ConfigurationError
        An unknown name (the message lists the known ones), a repeated or empty choice.
    """
    items: list[str] = []
    if isinstance(choice, str):
        parts: Sequence[object] = choice.split(",")
    elif isinstance(choice, Sequence):
        parts = list(choice)
    else:
        raise ConfigurationError(f"{where} = {choice!r}: give a plant name or a list of them"
                                 f" ({_known()})")
    for part in parts:
        if not isinstance(part, str):
            raise ConfigurationError(f"{where}: {part!r} is not a plant name; known: {_known()}")
        name = part.strip()
        items += ALIASES.get(name, (name,))
    if not items or any(not n for n in items):
        raise ConfigurationError(f"{where}: an empty plant name; choose from {_known()}")
    unknown = [n for n in items if n not in ROSTER.plants]
    if unknown:
        raise ConfigurationError(f"{where}: unknown plant {unknown[0]!r}; choose from {_known()}")
    if len(set(items)) != len(items):
        twice = sorted({n for n in items if items.count(n) > 1})
        raise ConfigurationError(f"{where}: plant {twice[0]!r} chosen twice; choose each of"
                                 f" {_known()} once")
    return tuple(n for n in ROSTER.names() if n in items)


def _known() -> str:
    return ", ".join([*ROSTER.names(), *(f"{a} (= {','.join(v)})" for a, v in ALIASES.items())])


def plant_key(plants: Sequence[str]) -> str:
    """The canonical text of a plant choice (sweep run keys): an alias where one fits."""
    plants = tuple(plants)
    for alias, members in ALIASES.items():
        if plants == members:
            return alias
    return ",".join(plants)


def pairs(plants: Sequence[str]) -> list[tuple[PlantKind, PlantKind]]:
    """Every pair of the chosen plants, each once, in canonical order (none for fewer
    than two)."""
    kinds = [p for p in ROSTER if p.name in set(plants)]
    return [(a, b) for i, a in enumerate(kinds) for b in kinds[i + 1:]]


def pair_prefix(a: str, b: str) -> str:
    """Prefix of the agreement metrics of plants ``a`` and ``b``: ``""`` for the historical
    kinematic–MuJoCo pair, else ``"{a}_vs_{b}_"``."""
    return "" if (a, b) == ALIASES["both"] else f"{a}_vs_{b}_"


def pair_metric_names(a: str, b: str) -> tuple[str, ...]:
    """The agreement metric names of plants ``a`` and ``b`` (canonical order)."""
    return tuple(pair_prefix(a, b) + m for m in PAIR_METRICS)


def metric_names(plants: Sequence[str], has_goal: bool) -> frozenset[str]:
    """Names of the metrics a run through ``plants`` reports.

    Parameters
    ----------
    plants : sequence of str
        Plant names (already parsed).
    has_goal : bool
        Whether the reference has a goal point (adds ``*_final_goal_distance``).
    """
    tracking = TRACKING_METRICS + ((GOAL_METRIC,) if has_goal else ())
    names: list[str] = []
    for p in ROSTER:
        if p.name in plants:
            names += [f"{r.prefix}_{m}" for r in p.runs for m in tracking]
            names += [*p.own_metric_names, *p.internal_metric_names]
    for a, b in pairs(plants):
        names += pair_metric_names(a.name, b.name)
    return frozenset(names)
