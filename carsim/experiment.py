"""One scenario through every plant on the same time grid, with its metrics."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from carsim.console import ProgressFn
from carsim.errors import CarsimError, ConfigurationError
from carsim.fast.dispatch import run_sampled_auto
from carsim.kinematic_plant import KinematicPlant
from carsim.metrics import (
    Metric,
    agreement_metrics,
    physics_metrics,
    sampling_metrics,
    tracking_metrics,
)
from carsim.plant import Plant
from carsim.preflight import check_budget, estimate
from carsim.scenario import Scenario
from carsim.simulate import run_continuous, take_partial
from carsim.trajectory import Trajectory

PlantChoice = Literal["kinematic", "physics", "both"]
PLANT_CHOICES: tuple[str, ...] = ("kinematic", "physics", "both")


#: How far the physics plant's wheelbase [m] and steering limit [rad] may differ from the
#: controller's: a car built to them reads them back exact to ~1e-15; more is another car.
CAR_MATCH_TOL = 1e-9


def make_physics_plant(scenario: Scenario) -> Plant:
    """The MuJoCo car built to the scenario's car parameters and physics options."""
    from carsim.physics import MujocoPlant  # imports mujoco: only when needed

    return MujocoPlant(scenario.physics, scenario.params)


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
            f"scenario {scenario.name!r}: the physics plant is a different car from the"
            f" controller's: plant L = {got.L!r} m, M = {got.M!r} rad; scenario [car]"
            f" L = {want.L!r} m, M = {want.M!r} rad. Build the plant from the scenario"
            " (carsim.experiment.make_physics_plant) or set [car] to the plant's values")


@dataclass(frozen=True)
class Failure:
    """Why a run stopped before its horizon.

    Attributes
    ----------
    plant : str
        Label of the run that raised (``"kinematic-continuous"``, ``"kinematic-sampled"``,
        ``"physics"``).
    error : Exception
        What it raised.
    """

    plant: str
    error: Exception

    def as_dict(self) -> dict[str, object]:
        """The typed error as plain values: class, message, cause, time, state, plant."""
        err = self.error
        t = getattr(err, "t", None)
        state = getattr(err, "state", None)
        return {
            "plant": self.plant,
            "class": type(err).__name__,
            "message": str(err),
            "cause": getattr(err, "cause", None) or getattr(err, "what", None),
            "t": float(t) if isinstance(t, int | float) else None,
            "state": dict(state) if isinstance(state, dict) else None,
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
        By label: ``"kinematic-continuous"``, ``"kinematic-sampled"``, ``"physics"``.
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
    loops : dict[str, str]
        Which loop ran each sampled run, by label: ``"compiled"`` or ``"python"``
        (:mod:`carsim.fast.dispatch`; the logs are the same bit for bit).
    """

    scenario: Scenario
    runs: dict[str, Trajectory]
    metrics: dict[str, Metric]
    wall_time: dict[str, float] = field(default_factory=dict)
    failure: Failure | None = None
    physics_car: dict[str, dict[str, float | str]] | None = None
    loops: dict[str, str] = field(default_factory=dict)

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


def run_scenario(scenario: Scenario, plant: PlantChoice = "both",
                 progress: Callable[[str], ProgressFn | None] | None = None,
                 physics_factory: Callable[[Scenario], Plant] = make_physics_plant,
                 keep_partial: bool = False) -> RunResult:
    """Run ``scenario`` through the chosen plants on one time grid and compute metrics.

    The kinematic side is run twice: in continuous time (the paper) and in the same
    sampled-data form as the physics car, so that the physics-vs-kinematic comparison does
    not book sampling as physics error; sampling is reported on its own.

    Parameters
    ----------
    scenario : Scenario
        The experiment.
    plant : {"kinematic", "physics", "both"}
        Which plants to run.
    progress : callable(label) -> progress function, optional
        Gives a progress callback for each run.
    physics_factory : callable(Scenario) -> Plant
        Builds the physics plant (tests substitute variants here), before any run; a plant
        whose ``params`` differ from the scenario's is refused (:func:`check_plant_car`).
    keep_partial : bool
        When a run raises (anything but a :class:`ConfigurationError`): False re-raises
        its error; True raises :class:`RunFailedError` with everything logged until then.

    Returns
    -------
    RunResult

    Raises
    ------
    ConfigurationError
        Bad input, or a run that would exceed the memory limit (:mod:`carsim.preflight`).
    """
    if plant not in PLANT_CHOICES:
        raise ConfigurationError(f"plant={plant!r}; choose one of {', '.join(PLANT_CHOICES)}")
    sc = scenario
    check_budget(estimate(sc.horizon, sc.control_period, plant), f"scenario {sc.name!r}")
    runs: dict[str, Trajectory] = {}
    wall: dict[str, float] = {}
    loops: dict[str, str] = {}
    physics_car = None
    if plant in ("physics", "both"):  # built first: a car that cannot run fails at once
        phys_plant = physics_factory(sc)
        check_plant_car(phys_plant, sc)
        geometry = getattr(phys_plant, "geometry", None)
        physics_car = geometry() if callable(geometry) else None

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
                               physics_car, loops)
            raise RunFailedError(result) from exc
        wall[label] = time.perf_counter() - t0

    def cb(label: str) -> ProgressFn | None:
        return progress(label) if progress is not None else None

    if plant in ("kinematic", "both"):
        timed("kinematic-continuous", lambda: run_continuous(
            sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period))

        def kinematic() -> Trajectory:
            traj, loops["kinematic-sampled"] = run_sampled_auto(
                sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                sc.horizon, sc.control_period, "kinematic-sampled", cb("kinematic-sampled"))
            return traj

        timed("kinematic-sampled", kinematic)
    if plant in ("physics", "both"):

        def physics() -> Trajectory:
            traj, loops["physics"] = run_sampled_auto(
                sc.controller(), phys_plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                sc.control_period, "physics", cb("physics"))
            return traj

        timed("physics", physics)

    return RunResult(sc, runs, _metrics(sc, runs), wall, physics_car=physics_car, loops=loops)


def _metrics(sc: Scenario, runs: dict[str, Trajectory]) -> dict[str, Metric]:
    """The metrics of the (complete) runs there are."""
    metrics: list[Metric] = []
    goal = sc.reference.goal
    for label, prefix in (("kinematic-continuous", "continuous"),
                          ("kinematic-sampled", "kinematic"), ("physics", "physics")):
        if label in runs:
            metrics += tracking_metrics(runs[label], prefix, sc.steady_seconds, goal)
    if "kinematic-sampled" in runs and "kinematic-continuous" in runs:
        metrics += sampling_metrics(runs["kinematic-sampled"], runs["kinematic-continuous"])
    if "physics" in runs:
        metrics += physics_metrics(runs["physics"])
        if "kinematic-sampled" in runs:
            metrics += agreement_metrics(runs["physics"], runs["kinematic-sampled"])
    return {m.name: m for m in metrics}
