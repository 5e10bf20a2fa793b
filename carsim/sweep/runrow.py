"""One sweep run in a worker: a resolved scenario in, a compact picklable row out.

The row holds every metric, the status (``ok``, ``check_failed``, ``failed`` with the error
class, cause, time and plant), each plant's outcome (for region-of-attraction maps), the
lateral-acceleration coordinate ``a_y / (mu g)`` and the soft-contact creep prediction of the
error budget. It is a pure function of the scenario (plus the versions it reports), which
is what makes run keys, resumption and bit-identical backends possible; only ``wall_time``
and ``cpu_time`` differ between two runs of the same scenario.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

import carsim
from carsim.errors import ControllerSingularityError, SimulationError
from carsim.experiment import PlantChoice, RunResult, run_scenario
from carsim.metrics import Metric, agreement_metrics, check_tolerances
from carsim.scenario import Scenario
from carsim.sweep.timescale import lateral_acceleration
from carsim.threads import cached_physics_plant

#: Standard gravity [m/s^2], MuJoCo's default ``gravity="0 0 -9.81"`` (the scene keeps it).
GRAVITY = 9.81
#: Below this speed [m/s] the car's path curvature is undefined; creep prediction is 0 there.
_MIN_SPEED = 1e-6
_CAR_XML = Path(carsim.__file__).resolve().parent / "models" / "car.xml"

#: Outcomes of one plant's run, in the order the maps list them.
OUTCOMES = ("converged", "not_converged", "singular", "sim_failure", "error", "not_run")


@cache
def mjcf_tyre_contact() -> tuple[float, float]:
    """(friction, contact time constant [s]) of the tyre default class in the shipped MJCF."""
    root = ET.parse(_CAR_XML).getroot()
    for default in root.iter("default"):
        if default.get("class") == "tyre":
            geom = default.find("geom")
            if geom is not None:
                return (float(geom.get("friction", "1").split()[0]),
                        float(geom.get("solref", "0.02 1").split()[0]))
    return (1.0, 0.02)  # MuJoCo's own defaults


def versions() -> dict[str, str]:
    """Versions that key a run: carsim and mujoco (read without importing mujoco)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        mj = version("mujoco")
    except PackageNotFoundError:
        mj = "absent"
    return {"carsim": carsim.__version__, "mujoco": mj}


def contact_of(sc: Scenario) -> tuple[float, float]:
    """(mu, tau_c [s]) the physics car runs with: the scenario's if it sets them, else MJCF."""
    mu0, tau0 = mjcf_tyre_contact()
    mu = getattr(sc.physics, "friction", None)
    tau = getattr(sc.physics, "contact_timeconst", None)
    return (float(mu) if mu is not None else mu0, float(tau) if tau is not None else tau0)


def _error_fields(plant: str, exc: BaseException) -> dict[str, Any]:
    cause = getattr(exc, "cause", None) or getattr(exc, "what", None)
    t = getattr(exc, "t", None)
    return {"error_class": type(exc).__name__, "error_cause": None if cause is None
            else str(cause), "error_time": None if t is None else float(t),
            "error_plant": plant, "error_message": str(exc).splitlines()[0][:500]}


def _outcome(exc: BaseException | None, result: RunResult | None, prefix: str,
             tol: float) -> str:
    if exc is not None:
        if isinstance(exc, ControllerSingularityError):
            return "singular"
        if isinstance(exc, SimulationError):
            return "sim_failure"
        return "error"
    if result is None:
        return "not_run"
    m = result.metrics
    final = m.get(f"{prefix}_final_goal_distance") or m.get(f"{prefix}_final_error")
    return "converged" if final is not None and final.value <= tol else "not_converged"


def _creep(result: RunResult, tau_c: float) -> dict[str, float]:
    """Error budget: lateral creep predicted ``a_c tau_c / 2`` against the measured slip."""
    traj = result.runs["physics"]
    if "lateral_slip" not in traj.signals or len(traj.t) < 3:
        return {}
    speed = traj.signals.get("speed", traj.u1)
    a_c = np.abs(speed * np.gradient(traj.theta, traj.t))
    a_c[np.abs(speed) < _MIN_SPEED] = 0.0
    pred = 0.5 * tau_c * a_c
    slip = np.abs(traj.signals["lateral_slip"])
    pred_rms = float(np.sqrt(np.mean(pred * pred)))
    slip_rms = float(np.sqrt(np.mean(slip * slip)))
    return {"creep_pred_max": float(pred.max()), "creep_pred_rms": pred_rms,
            "car_lat_accel_max": float(a_c.max()),
            "slip_ratio": slip_rms / pred_rms if pred_rms > 0 else math.nan}


def run_row(scenario: Scenario, plant: PlantChoice = "both",
            converge_tol: float = 0.01) -> dict[str, Any]:
    """Run ``scenario`` through the chosen plants; the row of the results store.

    Each plant runs on its own (``run_scenario(sc, "kinematic")`` and ``"physics"``), so a
    singular ideal run still leaves the physics run's outcome, and the agreement metrics
    are computed from the two trajectories exactly as ``run_scenario(sc, "both")`` does.
    """
    sc = scenario
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    row: dict[str, Any] = {"status": "ok", "error_class": None, "error_cause": None,
                           "error_time": None, "error_plant": None, "error_message": None}
    named: dict[str, Metric] = {}
    results: dict[str, RunResult] = {}
    errors: dict[str, BaseException] = {}
    if plant in ("kinematic", "both"):
        label = ["kinematic-continuous"]

        def note(name: str) -> None:  # which run is going (the progress hook says so)
            label[0] = name

        try:
            results["kinematic"] = run_scenario(sc, "kinematic", progress=note)
        except Exception as exc:
            errors["kinematic"] = exc
            row.update(_error_fields(label[0], exc))
    if plant in ("physics", "both"):
        try:
            # One MuJoCo model per worker and car configuration, reset for every run (the
            # same logs as a fresh plant: tests/test_fast_threads.py); saves its build.
            results["physics"] = run_scenario(sc, "physics",
                                              physics_factory=cached_physics_plant)
        except Exception as exc:
            errors["physics"] = exc
            if not errors.get("kinematic"):
                row.update(_error_fields("physics", exc))
    for res in results.values():
        named.update(res.metrics)
    if "kinematic" in results and "physics" in results:
        named.update({m.name: m for m in agreement_metrics(
            results["physics"].runs["physics"], results["kinematic"].runs["kinematic-sampled"])})
    metrics = {k: m.value for k, m in named.items()}
    mu, tau_c = contact_of(sc)
    if "physics" in results:
        row.update(_creep(results["physics"], tau_c))
    failed_checks = [c.metric for c in check_tolerances(
        sc.name, named, sc.tolerances) if not c.passed]
    row["failed_checks"] = ",".join(failed_checks) or None
    if errors:
        row["status"] = "failed"
    elif failed_checks:
        row["status"] = "check_failed"
    for p, prefix in (("kinematic", "kinematic"), ("physics", "physics")):
        if plant in (p, "both"):
            row[f"outcome_{p}"] = _outcome(errors.get(p), results.get(p), prefix, converge_tol)
    t = np.linspace(0.0, sc.horizon, max(2, round(sc.horizon / sc.control_period) + 1))
    a_y = float(lateral_acceleration(sc.reference, t).max())
    d = sc.reference.sample_array(t)
    row.update({"ref_speed_max": float(np.hypot(d[:, 1, 0], d[:, 1, 1]).max()),
                "ref_lat_accel_max": a_y, "ay_over_mu_g": a_y / (mu * GRAVITY),
                "mu": mu, "tau_c": tau_c,
                "physics_steps": round(sc.horizon / sc.physics.timestep)
                if plant != "kinematic" else 0})
    row["metrics"] = metrics
    row["versions"] = versions()
    row["wall_time"] = time.perf_counter() - t_start
    row["cpu_time"] = time.process_time() - cpu_start
    return row

