"""One scenario through every plant on the same time grid, with its metrics."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace

from carsim.console import ProgressFn
from carsim.errors import CarsimError, ConfigurationError, failure_fields
from carsim.fast.dispatch import run_continuous_auto, run_sampled_auto
from carsim.kinematic_plant import KinematicPlant
from carsim.metrics import Metric, agreement_metrics, tracking_metrics
from carsim.physics.config import PhysicsConfig
from carsim.plant import Plant
from carsim.preflight import check_budget, estimate
from carsim.roster import (
    DEFAULT_PLANTS,
    PHYSICS,
    ROSTER,
    PlantChoice,
    pair_prefix,
    pairs,
    parse_plants,
    resolve,
)
from carsim.scenario import Scenario
from carsim.sensing import SensorConfig
from carsim.simulate import run_sampled, take_partial
from carsim.trajectory import Trajectory

__all__ = ["PlantChoice", "RunResult", "RunFailedError", "Failure", "run_scenario",
           "make_kinematic_plant", "make_physics_plant", "check_plant_car", "shared_sensor"]


#: How far the physics plant's wheelbase [m] and steering limit [rad] may differ from the
#: controller's: a car built to them reads them back exact to ~1e-15; more is another car.
CAR_MATCH_TOL = 1e-9


def shared_sensor(scenario: Scenario) -> SensorConfig | None:
    """The MuJoCo car's sensor model for the other sampled runs, or None (ideal sensors).

    The scenario's ``[physics]`` noise, latency and seed when ``physics.sensing`` is
    ``"shared"`` (:mod:`carsim.sensing`) and they are not ideal; None otherwise.
    """
    ph = scenario.physics
    sensor = ph.sensor
    return sensor if ph.sensing == "shared" and not sensor.ideal else None


def make_kinematic_plant(scenario: Scenario) -> Plant:
    """The ideal kinematic car of the scenario (model (2), ideal actuators), measuring
    through the car's sensor model when it is shared (:func:`shared_sensor`)."""
    return KinematicPlant(scenario.params, shared_sensor(scenario))


def make_single_track_plant(scenario: Scenario) -> Plant:
    """The dynamic single-track car of the scenario (CommonRoad's ST or STD model).

    The vehicle is the scenario's (``[car] preset``), else the ``paper`` preset: the shipped
    MuJoCo car's mass, inertia and centre of mass, with the scenario's wheelbase. It
    measures through the car's sensor model when it is shared (:func:`shared_sensor`).
    """
    from carsim.vehicle.plant import SingleTrackPlant
    from carsim.vehicle.presets import preset

    vehicle = scenario.vehicle
    if vehicle is None:
        vehicle = preset("paper")
        if vehicle.L != scenario.params.L:  # a [car] L without a preset: same CoM share
            share = scenario.params.L / vehicle.L
            vehicle = replace(vehicle, l_f=vehicle.l_f * share,
                              l_r=scenario.params.L - vehicle.l_f * share)
    cfg = scenario.single_track
    return SingleTrackPlant(scenario.params, vehicle, model=cfg.model,  # type: ignore[arg-type]
                            mode=cfg.mode, steer_gain=cfg.steer_gain,  # type: ignore[arg-type]
                            speed_gain=cfg.speed_gain, sensor=shared_sensor(scenario))


def physics_config(scenario: Scenario) -> PhysicsConfig:
    """The MuJoCo car's configuration: the scenario's ``[physics]``, and with a ``[car]``
    preset other than the shipped car, the car built to that preset
    (:func:`carsim.physics.preset_car.preset_car`: mass, centre of mass, yaw inertia, track,
    wheels, servos), the ``[physics]`` values the scenario sets taking precedence. Its tyres
    are ``physics.tyre`` as for every car (point contacts by default); magic-formula tyres
    take the preset's coefficients unless ``tyre_preset`` names others."""
    from carsim.vehicle.presets import PRESETS, preset

    vehicle = scenario.vehicle
    if vehicle is None or vehicle == preset("paper"):
        return scenario.physics
    from carsim.physics.preset_car import preset_car  # compiles models: only when needed

    default = PhysicsConfig()
    given = {f.name: getattr(scenario.physics, f.name) for f in fields(PhysicsConfig)
             if getattr(scenario.physics, f.name) != getattr(default, f.name)}
    given["tyre"] = scenario.physics.tyre
    given.setdefault("tyre_preset", vehicle.name if vehicle.name in PRESETS else "paper")
    return preset_car(vehicle, **given)[1]


def make_physics_plant(scenario: Scenario) -> Plant:
    """The MuJoCo car built to the scenario's car parameters and physics options
    (:func:`physics_config`)."""
    from carsim.physics import MujocoPlant  # imports mujoco: only when needed

    return MujocoPlant(physics_config(scenario), scenario.params)


def check_plant_car(plant: Plant, scenario: Scenario) -> None:
    """Refuse a plant whose wheelbase or steering limit is not the controller's.

    Raises
    ------
    ConfigurationError
        Naming both cars' ``L`` and ``M``.
    """
    got, want = plant.params, scenario.params
    if abs(got.L - want.L) > CAR_MATCH_TOL or abs(got.M - want.M) > CAR_MATCH_TOL:
        raise ConfigurationError(
            f"scenario {scenario.name!r}: the plant is a different car from the"
            f" controller's: plant L = {got.L!r} m, M = {got.M!r} rad; scenario [car]"
            f" L = {want.L!r} m, M = {want.M!r} rad. Build the plant from the scenario"
            " (carsim.experiment.make_physics_plant) or set [car] to the plant's values")


@dataclass(frozen=True)
class Failure:
    """Why a run stopped before its horizon.

    Attributes
    ----------
    plant : str
        Label of the run that raised (a :class:`carsim.roster.RunKind` label).
    error : Exception
        What it raised.
    """

    plant: str
    error: Exception

    def as_dict(self) -> dict[str, object]:
        """The typed error as plain values: class, message, cause, time, state, plant."""
        cause, t, state = failure_fields(self.error)
        return {
            "plant": self.plant,
            "class": type(self.error).__name__,
            "message": str(self.error),
            "cause": cause,
            "t": t,
            "state": state,
        }


class RunFailedError(CarsimError):
    """A run of a scenario raised; :attr:`result` holds what was logged up to then.

    Attributes
    ----------
    result : RunResult
        The completed runs with their metrics, the failed run's log up to the failure (in
        ``runs``, without metrics) and :attr:`RunResult.failure`.
    """

    def __init__(self, result: RunResult) -> None:
        self.result = result
        failure = result.failure
        assert failure is not None
        super().__init__(f"the {failure.plant} run failed: {failure.error}")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.result,))


@dataclass(frozen=True)
class RunResult:
    """Everything one scenario run produced.

    Attributes
    ----------
    scenario : Scenario
        What was run.
    runs : dict[str, Trajectory]
        By run label (:data:`carsim.roster.ROSTER`), in roster order.
    metrics : dict[str, Metric]
        By metric name.
    wall_time : dict[str, float]
        Wall-clock seconds spent on each run, by label.
    failure : Failure or None
        Why a run stopped before its horizon.
    physics_car : dict or None
        The physics plant's car read back from its compiled model (``geometry()``:
        ``{name: {"value", "unit"}}``); None without a physics run or a plant that has no
        ``geometry``.
    cars : dict[str, dict]
        ``geometry()`` of every built plant that has one, by plant name.
    loops : dict[str, str]
        Which loop ran each sampled run, by label: ``"compiled"``, ``"compiled plant"``
        (a controller written in Python on the compiled MuJoCo plant) or ``"python"``
        (:mod:`carsim.fast.dispatch`; the logs are the same bit for bit).
    sensed : tuple of str
        Labels of the runs whose measurements went through the sensor model (noise or
        latency, :mod:`carsim.sensing`); the others measured their true state.
    """

    scenario: Scenario
    runs: dict[str, Trajectory]
    metrics: dict[str, Metric]
    wall_time: dict[str, float] = field(default_factory=dict)
    failure: Failure | None = None
    physics_car: dict[str, dict[str, float | str]] | None = None
    loops: dict[str, str] = field(default_factory=dict)
    cars: dict[str, dict[str, dict[str, float | str]]] = field(default_factory=dict)
    sensed: tuple[str, ...] = ()

    @property
    def status(self) -> str:
        """``"completed"``, or ``"failed"`` when a run raised (see :attr:`failure`)."""
        return "completed" if self.failure is None else "failed"

    def value(self, name: str) -> float:
        """The value of metric ``name``; the error lists the metrics there are."""
        try:
            return self.metrics[name].value
        except KeyError:
            raise ConfigurationError(
                f"no metric {name!r} in this run; there are: {', '.join(self.metrics)}"
            ) from None


def run_scenario(scenario: Scenario, plant: PlantChoice | None = None,
                 progress: Callable[[str], ProgressFn | None] | None = None,
                 physics_factory: Callable[[Scenario], Plant] | None = None,
                 keep_partial: bool = False,
                 factories: Mapping[str, Callable[[Scenario], Plant]] | None = None,
                 note: Callable[[str], None] | None = None,
                 ) -> RunResult:
    """Run ``scenario`` through the chosen plants on one time grid and compute metrics.

    The kinematic side is run twice: in continuous time (the paper) and in the same
    sampled-data form as the other plants, so that a comparison between plants does not
    book sampling as plant error; sampling is reported on its own. With
    ``physics.sensing = "shared"`` (the default) every sampled run measures through the
    MuJoCo car's sensor model (same noise draw for draw, same latency), so that it does not
    book sensing as plant error either; the continuous run stays noise-free.

    Parameters
    ----------
    scenario : Scenario
        The experiment.
    plant : str or sequence of str, optional
        Which plants to run (:func:`carsim.roster.parse_plants`: names, ``"both"``, or a
        comma-separated list); default: the scenario's ``plants``, else ``"both"``.
    progress : callable(label) -> progress function, optional
        Gives a progress callback for each run.
    physics_factory : callable(Scenario) -> Plant, optional
        Builds the physics plant (shorthand for ``factories={"physics": ...}``).
    keep_partial : bool
        When a run raises (anything but a :class:`ConfigurationError`): False re-raises
        its error; True raises :class:`RunFailedError` with everything logged until then.
    factories : mapping of plant name to callable(Scenario) -> Plant, optional
        Plant builders replacing the roster's (tests substitute variants here); every plant
        is built before any run, and one whose ``params`` differ from the scenario's is
        refused (:func:`check_plant_car`).
    note : callable(str), optional
        Gets the one-line reason of each run that falls back to the Python loop
        (:func:`carsim.fast.dispatch.run_sampled_auto`; default: printed on stderr).

    Returns
    -------
    RunResult

    Raises
    ------
    ConfigurationError
        Bad input, or a run that would exceed the memory limit (:mod:`carsim.preflight`).
    """
    sc = scenario
    chosen = parse_plants(plant if plant is not None else sc.plants or DEFAULT_PLANTS, "plant")
    kinds = [ROSTER[name] for name in chosen]
    check_budget(estimate(sc.horizon, sc.control_period, chosen), f"scenario {sc.name!r}")
    builders = dict(factories or {})
    if physics_factory is not None:
        builders.setdefault(PHYSICS.name, physics_factory)
    runs: dict[str, Trajectory] = {}
    wall: dict[str, float] = {}
    loops: dict[str, str] = {}
    built: dict[str, Plant] = {}
    cars: dict[str, dict[str, dict[str, float | str]]] = {}
    for kind in kinds:  # built first: a car that cannot run fails at once
        p = builders.get(kind.name, resolve(kind.factory))(sc)
        check_plant_car(p, sc)
        built[kind.name] = p
        geometry = getattr(p, "geometry", None)
        if callable(geometry):
            cars[kind.name] = geometry()
    physics_car = cars.get(PHYSICS.name)
    sensed = tuple(run.label for kind in kinds for run in kind.runs
                   if run.sampled and not getattr(built[kind.name], "ideal_sensors", True))

    def timed(label: str, fn: Callable[[], Trajectory]) -> None:
        t0 = time.perf_counter()
        try:
            runs[label] = fn()
        except ConfigurationError as exc:
            take_partial(exc)
            raise
        except Exception as exc:
            partial = take_partial(exc)
            if not keep_partial:
                raise
            wall[label] = time.perf_counter() - t0
            done = dict(runs)
            logged = dict(done, **({label: partial} if partial is not None else {}))
            result = RunResult(sc, logged, _metrics(sc, done), wall, Failure(label, exc),
                               physics_car, loops, cars, sensed)
            raise RunFailedError(result) from exc
        wall[label] = time.perf_counter() - t0

    for kind in kinds:
        for run in kind.runs:
            label = run.label
            if not run.sampled:

                def continuous(label: str = label) -> Trajectory:
                    return run_continuous_auto(sc.controller(), sc.initial, sc.u1, sc.p1,
                                               sc.horizon, sc.control_period, label)

                timed(label, continuous)
                continue

            def sampled(label: str = label, p: Plant = built[kind.name],
                        compiled: bool = run.compiled) -> Trajectory:
                cb = progress(label) if progress is not None else None
                args = (sc.controller(), p, sc.initial, sc.u1, sc.p1, sc.horizon,
                        sc.control_period, label, cb)
                if not compiled:  # the roster says no compiled loop exists: no fallback note
                    loops[label] = "python"
                    return run_sampled(*args)
                traj, loops[label] = run_sampled_auto(*args, note=note)
                return traj

            timed(label, sampled)

    return RunResult(sc, runs, _metrics(sc, runs), wall, physics_car=physics_car, loops=loops,
                     cars=cars, sensed=sensed)


def _metrics(sc: Scenario, runs: dict[str, Trajectory]) -> dict[str, Metric]:
    """The metrics of the (complete) runs there are."""
    metrics: list[Metric] = []
    goal = sc.reference.goal
    for kind in ROSTER:
        for run in kind.runs:
            if run.label in runs:
                metrics += tracking_metrics(runs[run.label], run.prefix, sc.steady_seconds, goal)
    for kind in ROSTER:
        if kind.internal_metrics is not None and all(r.label in runs for r in kind.runs):
            metrics += resolve(kind.internal_metrics)(*(runs[r.label] for r in kind.runs))
    present = [kind.name for kind in ROSTER if kind.compared.label in runs]
    for kind in ROSTER:
        if kind.name in present and kind.own_metrics is not None:
            metrics += resolve(kind.own_metrics)(runs[kind.compared.label], sc)
    for a, b in pairs(present):
        metrics += agreement_metrics(runs[b.compared.label], runs[a.compared.label],
                                     pair_prefix(a.name, b.name), (b.name, a.name)
                                     if pair_prefix(a.name, b.name) else ("phys", "kin"))
    return {m.name: m for m in metrics}
