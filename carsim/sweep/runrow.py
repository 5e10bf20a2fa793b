"""One sweep run in a worker: a resolved scenario in, a compact picklable row out.

The row holds every metric, the status (``ok``, ``check_failed``, ``failed`` with the error
class, cause, time and plant), each plant's outcome (for region-of-attraction maps), the
lateral-acceleration coordinate ``a_y / (mu g)`` and the soft-contact creep prediction of the
error budget. It is a pure function of the scenario (plus the versions it reports), which
is what makes run keys, resumption and bit-identical backends possible; only ``wall_time``
and ``cpu_time`` differ between two runs of the same scenario.
"""

from __future__ import annotations

import functools
import time
from typing import Any

import numpy as np

from carsim.errors import ControllerSingularityError, SimulationError, failure_fields
from carsim.experiment import RunFailedError, RunResult, run_scenario
from carsim.fast.dispatch import run_continuous_auto, run_sampled_auto
from carsim.metrics import Metric, agreement_metrics, check_tolerances, contact_of, tracking_metrics
from carsim.roster import (
    DEFAULT_PLANTS,
    PHYSICS,
    ROSTER,
    PlantChoice,
    PlantKind,
    RunKind,
    pair_prefix,
    pairs,
    parse_plants,
    resolve,
)
from carsim.scenario import Scenario
from carsim.sweep.timescale import lateral_acceleration
from carsim.threads import cached_physics_plant
from carsim.vehicle.presets import preset
from carsim.version import __version__

#: Standard gravity [m/s^2], MuJoCo's default ``gravity="0 0 -9.81"`` (the scene keeps it).
GRAVITY = 9.81

#: Key of the row's Python-loop notes (the reasons, one a line; None when every sampled run
#: was compiled): the driver reports them in the sweep's banner and does not store them.
PYTHON_LOOP = "python_loop"

#: Outcomes of one plant's run, in the order the maps list them.
OUTCOMES = ("converged", "not_converged", "singular", "sim_failure", "error", "not_run")


def versions() -> dict[str, str]:
    """Versions that key a run: carsim and mujoco (read without importing mujoco)."""
    return dict(_installed_versions())


@functools.cache
def _installed_versions() -> tuple[tuple[str, str], ...]:
    # Read once per process: the installed metadata is parsed on every read (ms, holding
    # the GIL in every run of a thread sweep), and it does not change under a process.
    from importlib.metadata import PackageNotFoundError, version

    try:
        mj = version("mujoco")
    except PackageNotFoundError:
        mj = "absent"
    return (("carsim", __version__), ("mujoco", mj))


def _error_fields(plant: str, exc: BaseException) -> dict[str, Any]:
    cause, t, _ = failure_fields(exc)
    return {"error_class": type(exc).__name__, "error_cause": cause, "error_time": t,
            "error_plant": plant, "error_message": str(exc).splitlines()[0][:500]}


def outcome_column(kind: PlantKind, run: RunKind) -> str:
    """The row column of ``run``'s outcome: ``outcome_{plant}`` for the plant's compared run
    (the sampled loop every plant shares), ``outcome_{prefix}`` for its other runs
    (``outcome_continuous``, the ideal model in continuous time)."""
    return f"outcome_{kind.name}" if run == kind.compared else f"outcome_{run.prefix}"


def _outcome(exc: BaseException | None, metrics: dict[str, Metric] | None, prefix: str,
             tol: float) -> str:
    if exc is not None:
        if isinstance(exc, ControllerSingularityError):
            return "singular"
        if isinstance(exc, SimulationError):
            return "sim_failure"
        return "error"
    if metrics is None:
        return "not_run"
    final = metrics.get(f"{prefix}_final_goal_distance") or metrics.get(f"{prefix}_final_error")
    return "converged" if final is not None and final.value <= tol else "not_converged"


def _run_alone(sc: Scenario, kind: PlantKind, run: RunKind) -> dict[str, Metric]:
    """The tracking metrics of one run of ``kind`` on its own (it raises as the run does)."""
    if run.sampled:
        traj, _ = run_sampled_auto(sc.controller(), resolve(kind.factory)(sc), sc.initial,
                                   sc.u1, sc.p1, sc.horizon, sc.control_period, run.label)
    else:
        traj = run_continuous_auto(sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon,
                                   sc.control_period, run.label)
    metrics = tracking_metrics(traj, run.prefix, sc.steady_seconds, sc.reference.goal)
    return {m.name: m for m in metrics}


def _run_outcomes(sc: Scenario, kind: PlantKind, failed_label: str, exc: BaseException,
                  done: dict[str, Metric], tol: float) -> tuple[dict[str, str],
                                                              dict[str, Metric]]:
    """Outcome of every run of a plant one of whose runs raised, and the metrics of the
    runs that completed: the runs after the failed one are run each on their own, so that
    the sampled ideal run has its own outcome when the continuous one is singular."""
    outcomes: dict[str, str] = {}
    metrics = dict(done)
    after = False
    for run in kind.runs:
        column = outcome_column(kind, run)
        if run.label == failed_label:
            outcomes[column], after = _outcome(exc, None, run.prefix, tol), True
        elif not after:
            outcomes[column] = _outcome(None, done, run.prefix, tol)
        else:
            try:
                own = _run_alone(sc, kind, run)
            except Exception as later:  # its own failure, its own outcome
                outcomes[column] = _outcome(later, None, run.prefix, tol)
                continue
            metrics.update(own)
            outcomes[column] = _outcome(None, own, run.prefix, tol)
    return outcomes, metrics


def run_row(scenario: Scenario, plant: PlantChoice = DEFAULT_PLANTS,
            converge_tol: float = 0.01) -> dict[str, Any]:
    """Run ``scenario`` through the chosen plants; the row of the results store.

    Each plant runs on its own (``run_scenario(sc, name)``), so a singular ideal run still
    leaves the other plants' outcomes, and the agreement metrics of every pair are computed
    from the compared runs exactly as ``run_scenario(sc, plants)`` does. Each run of a plant
    has its own outcome (:func:`outcome_column`): where one run of a plant raises, its later
    runs are run on their own, and the metrics of its completed runs are kept.
    """
    sc = scenario
    plants = parse_plants(plant, "plant")
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    row: dict[str, Any] = {"status": "ok", "error_class": None, "error_cause": None,
                           "error_time": None, "error_plant": None, "error_message": None}
    named: dict[str, Metric] = {}
    results: dict[str, RunResult] = {}
    errors: dict[str, BaseException] = {}
    outcomes: dict[str, str] = {}
    fallbacks: list[str] = []  # why a run fell back to the Python loop, one line each
    for name in plants:
        kind = ROSTER[name]
        label = [kind.runs[0].label]

        def note(run_label: str, label: list[str] = label) -> None:
            label[0] = run_label  # which run is going (the progress hook says so)

        # One MuJoCo model per worker and car configuration, reset for every run (the same
        # logs as a fresh plant: tests/test_fast_threads.py); saves its build.
        factories = {PHYSICS.name: cached_physics_plant}
        try:
            results[name] = run_scenario(sc, (name,), progress=note, factories=factories,
                                         keep_partial=True, note=fallbacks.append)
        except Exception as raised:
            exc = (raised.__cause__ if isinstance(raised, RunFailedError)
                   and raised.__cause__ is not None else raised)
            errors[name] = exc
            if row["error_class"] is None:
                row.update(_error_fields(label[0], exc))
            if isinstance(raised, RunFailedError) and raised.result.failure is not None:
                run_outcomes, kept = _run_outcomes(sc, kind, raised.result.failure.plant, exc,
                                                   raised.result.metrics, converge_tol)
                named.update(kept)
            else:  # raised before any run (building the plant): every run has its outcome
                run_outcomes = {outcome_column(kind, r): _outcome(exc, None, r.prefix,
                                                                  converge_tol)
                                for r in kind.runs}
            outcomes.update(run_outcomes)
    for res in results.values():
        named.update(res.metrics)
    for a, b in pairs(list(results)):
        named.update({m.name: m for m in agreement_metrics(
            results[b.name].runs[b.compared.label], results[a.name].runs[a.compared.label],
            pair_prefix(a.name, b.name))})
    metrics = {k: m.value for k, m in named.items()}
    mu, tau_c = contact_of(sc)
    if PHYSICS.name not in plants:  # a_y / (mu g) in the friction of the cars that ran
        mu = (sc.vehicle or preset("paper")).mu
    # A tolerance on a metric the chosen plants do not report is skipped, as by carsim run.
    failed_checks = [c.metric for c in check_tolerances(sc.name, named, sc.tolerances)
                     if c.metric in named and not c.passed]
    row["failed_checks"] = ",".join(failed_checks) or None
    if errors:
        row["status"] = "failed"
    elif failed_checks:
        row["status"] = "check_failed"
    for name in plants:
        kind = ROSTER[name]
        completed = results.get(name)
        for run in kind.runs:
            column = outcome_column(kind, run)
            row[column] = outcomes.get(column) or _outcome(
                None, completed.metrics if completed is not None else None, run.prefix,
                converge_tol)
    t = np.linspace(0.0, sc.horizon, max(2, round(sc.horizon / sc.control_period) + 1))
    a_y = float(lateral_acceleration(sc.reference, t).max())
    d = sc.reference.sample_array(t)
    row.update({"ref_speed_max": float(np.hypot(d[:, 1, 0], d[:, 1, 1]).max()),
                "ref_lat_accel_max": a_y, "ay_over_mu_g": a_y / (mu * GRAVITY),
                "mu": mu, "tau_c": tau_c,
                "physics_steps": round(sc.horizon / sc.physics.timestep)
                if PHYSICS.name in plants else 0})
    row["metrics"] = metrics
    row["versions"] = versions()
    row[PYTHON_LOOP] = "\n".join(dict.fromkeys(fallbacks)) or None
    row["wall_time"] = time.perf_counter() - t_start
    row["cpu_time"] = time.process_time() - cpu_start
    return row

