"""The report folder of a run: metrics.json, CSVs, plots and video, written whole or not at all.

A failed run writes its report too: ``"status": "failed"`` with the typed error, the logs
up to the failure, and the plots with the failure marked (no video).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from carsim.console import format_table
from carsim.controllers import DFL_KIND
from carsim.experiment import RunResult
from carsim.metrics import check_tolerances
from carsim.outputs import Destination, Replacement, claim
from carsim.plots import difference_panels, mark_failure, paper_panels, save_figure
from carsim.roster import ROSTER, pair_prefix, pairs
from carsim.trajectory import COLUMN_UNITS, Trajectory
from carsim.units import format_against, format_bound, format_quantity
from carsim.version import __version__


def csv_name(label: str) -> str:
    """File name of run ``label``'s CSV in the report folder (from the roster)."""
    return ROSTER.run(label).csv_name


def difference_file(a: str, b: str) -> str:
    """File name of the difference figure of plants ``a`` and ``b`` (``difference.png`` for
    the kinematic–MuJoCo pair, as ever)."""
    prefix = pair_prefix(a, b)
    return f"difference_{prefix.rstrip('_')}.png" if prefix else "difference.png"


def _jsonable(obj: object) -> object:
    if is_dataclass(obj) and not isinstance(obj, type):
        d: dict[str, object] = {"kind": type(obj).__name__}
        d.update({k: _jsonable(v) for k, v in asdict(obj).items()})
        return d
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def scenario_record(result: RunResult) -> dict[str, object]:
    """The scenario's parameters as plain JSON values."""
    sc = result.scenario
    return {
        "name": sc.name, "description": sc.description,
        "reference": {"kind": sc.reference.name, "describe": sc.reference.describe()},
        "gains": {"x": list(sc.gains.x), "y": list(sc.gains.y)},
        "initial": _jsonable(sc.initial), "u1": sc.u1, "p1": sc.p1, "horizon": sc.horizon,
        "control_period": sc.control_period, "params": _jsonable(sc.params),
        "policy": _jsonable(sc.policy), "w_source": sc.w_source,
        "physics": _jsonable(sc.physics), "steady_window": sc.steady_seconds,
        **({"controller": sc.control.describe()} if sc.control.kind != DFL_KIND else {}),
    }


def sensing_record(result: RunResult) -> dict[str, object]:
    """Which runs measured through the sensor model (:mod:`carsim.sensing`), and the model.

    ``mode`` is ``physics.sensing``; ``sensor_model`` the runs whose measurements had the
    noise and latency; ``true_state`` the runs that measured their true state (always the
    continuous-time ideal run; every run when the scenario has neither noise nor latency).
    """
    ph = result.scenario.physics
    return {"mode": ph.sensing, "noise_std": list(ph.noise_std), "latency": ph.latency,
            "seed": ph.seed, "sensor_model": list(result.sensed),
            "true_state": [label for label in result.runs if label not in result.sensed]}


def metrics_document(result: RunResult) -> dict[str, object]:
    """The content of metrics.json.

    ``status`` is ``"completed"`` or ``"failed"``; a failed run has ``failure`` (the typed
    error: plant, class, message, cause, time, state) and no checks (nothing to check).
    """
    from carsim.mujoco_gl import mujoco

    checks = ([] if result.failure is not None else
              check_tolerances(result.scenario.name, result.metrics, result.scenario.tolerances))
    skipped = [c.metric for c in checks if c.metric not in result.metrics]
    checks = [c for c in checks if c.metric in result.metrics]
    return {
        "carsim_version": __version__, "mujoco_version": mujoco.__version__,
        "status": result.status,
        "failure": _jsonable(result.failure.as_dict()) if result.failure is not None else None,
        "scenario": scenario_record(result),
        "physics_car": result.physics_car,
        "metrics": {k: _jsonable(m.as_dict()) for k, m in result.metrics.items()},
        "checks": [{"metric": c.metric, "value": _jsonable(c.value), "tolerance": c.tolerance,
                    "unit": c.unit, "passed": c.passed} for c in checks],
        "skipped_checks": skipped,
        "events": {label: [_jsonable(e) for e in tr.events]
                   for label, tr in result.runs.items()},
        "samples": {label: len(tr.t) for label, tr in result.runs.items()},
        "cars": result.cars,
        "sensing": sensing_record(result),
        "csv_columns": {csv_name(label): {name: COLUMN_UNITS.get(name, "?")
                                           for name in tr.columns()}
                        for label, tr in result.runs.items()},
        "wall_time_s": result.wall_time,
    }


def _head(traj: Trajectory, m: int) -> Trajectory:
    """The first ``m`` samples of ``traj``."""
    if m >= len(traj.t):
        return traj
    return dataclasses.replace(
        traj, t=traj.t[:m], state=traj.state[:m], measured=traj.measured[:m],
        compensator=traj.compensator[:m], inputs=traj.inputs[:m],
        reference=traj.reference[:m], signals={k: v[:m] for k, v in traj.signals.items()},
        qpos=traj.qpos[:m] if traj.qpos is not None else None)


def _failure_mark(result: RunResult) -> tuple[float, str, tuple[float, float] | None] | None:
    """(time, plant, position) of the failure, or None for a completed run."""
    failure = result.failure
    if failure is None:
        return None
    partial = result.runs.get(failure.plant)
    t = failure.as_dict()["t"]
    if not isinstance(t, float):
        t = float(partial.t[-1]) if partial is not None else 0.0
    xy = (float(partial.x[-1]), float(partial.y[-1])) if partial is not None else None
    return t, failure.plant, xy


#: What matplotlib (and numpy under it) raises on data it cannot draw: a state of 1e300 m,
#: a singular transform. A figure that cannot be drawn is left out of the report, said so in
#: metrics.json, and the rest of the report is written.
_PLOT_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError)


def _write_files(result: RunResult, folder: Path, video: Callable[[Path], object] | None,
                 overrides: Mapping[str, object] | None = None) -> None:
    for label, traj in result.runs.items():
        traj.write_csv(folder / csv_name(label))
    mark = _failure_mark(result)
    title = f"{result.scenario.name}: {result.scenario.description}"
    not_drawn: dict[str, str] = {}

    def draw(name: str, make: Callable[[], Any], marks: tuple[Any, ...] | None) -> None:
        try:
            fig = make()
            if marks is not None:
                mark_failure(fig, *marks)
            save_figure(fig, folder / name)
        except _PLOT_ERRORS as exc:
            import matplotlib.pyplot as plt  # carsim.plots chose the Agg backend

            plt.close("all")
            not_drawn[name] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"

    order = [r.label for r in ROSTER.runs() if r.label in result.runs]
    if order:
        ref = result.scenario.reference
        waypoints = np.array(ref.waypoints) if ref.waypoints is not None else None
        draw("paper_panels.png",
             lambda: paper_panels([result.runs[lbl] for lbl in order], title, goal=ref.goal,
                                  waypoints=waypoints), mark)
    present = [p.name for p in ROSTER if p.compared.label in result.runs]
    for a, b in pairs(present):
        first, second = result.runs[a.compared.label], result.runs[b.compared.label]
        m = min(len(first.t), len(second.t))
        diff_title = f"{result.scenario.name}: {b.title} minus {a.title} (same sampled-data loop)"

        def difference(first: Trajectory = first, second: Trajectory = second, m: int = m,
                       diff_title: str = diff_title) -> Any:
            return difference_panels(_head(second, m), _head(first, m), diff_title)

        draw(difference_file(a.name, b.name), difference,
             (mark[0], mark[1], None) if mark is not None else None)
    doc = metrics_document(result)
    doc["plots_not_drawn"] = not_drawn
    doc["overrides"] = _jsonable(dict(overrides or {}))
    (folder / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    if video is not None and result.failure is None:
        video(folder / "video.mp4")


def write_report(result: RunResult, out_dir: str | os.PathLike[str] | Destination,
                 video: Callable[[Path], object] | None = None, *,
                 force: bool = False,
                 overrides: Mapping[str, object] | None = None) -> Replacement:
    """Write the report folder of ``result``, atomically, replacing only carsim's reports.

    Everything is written into a temporary sibling folder which then replaces ``out_dir``,
    so an interrupted run leaves the previous report (or nothing) under that name. The
    rules of :mod:`carsim.outputs` apply: a folder carsim did not write is refused unless
    ``force``. A failed run (``result.failure``) gets its report too, without a video.

    Parameters
    ----------
    result : RunResult
        The run (completed or failed).
    out_dir : path or Destination
        Destination folder, or one already claimed with :func:`carsim.outputs.claim`
        before the run (then it is committed here, and its owner closes it).
    video : callable(path), optional
        Writes the video to the given path (``video.mp4`` inside the folder).
    force : bool
        Replace a file or a folder that is not a carsim report (``out_dir`` a path only).
    overrides : mapping of str to value, optional
        The command line's ``--set`` keys and values, recorded as metrics.json's
        ``"overrides"`` (``{}`` without any).

    Returns
    -------
    Replacement
        The folder, and what the previous report there had (see ``describe()``).
    """
    if isinstance(out_dir, Destination):
        _write_files(result, out_dir.tmp, video, overrides)
        return out_dir.commit()
    with claim(out_dir, result.scenario.name, force=force) as dest:
        _write_files(result, dest.tmp, video, overrides)
        return dest.commit()


def summary_table(result: RunResult) -> str:
    """A short plain-text table of the headline metrics, checks and events.

    Lengths and speeds are shown in the unit that fits them (mm below 1 cm); a checked value
    has the digits that show on which side of its tolerance it lies.
    """
    rows = [("metric", "value", "")]
    for m in result.metrics.values():
        if m.name.endswith(("_steady_error", "_final_error", "_final_goal_distance",
                            "_max_error")) or m.name.startswith(("max_", "sampling_max",
                                                                 "lateral_slip_max")):
            rows.append((m.name, format_quantity(m.value, m.unit), ""))
    if result.failure is not None:
        f = result.failure.as_dict()
        at = f" at t = {f['t']:.6g} s" if isinstance(f["t"], float) else ""
        rows.append((f"run FAILED: {f['plant']}{at}", str(f["class"]), ""))
        return format_table(rows, right=()) + _event_lines(result)
    checks = check_tolerances(result.scenario.name, result.metrics, result.scenario.tolerances)
    for c in checks:
        name = f"check {c.metric} <= {format_bound(c.tolerance, c.metric, c.unit)}"
        if c.metric not in result.metrics:
            rows.append((name, "-", "skipped (needs other plants: --plant)"))
            continue
        rows.append((name, format_against(c.value, c.tolerance, c.unit),
                     "PASS" if c.passed else "FAIL"))
    return format_table(rows, right=(1,)) + _event_lines(result)


def _event_lines(result: RunResult) -> str:
    """The controller's events (parked, coast), one line each, after the table."""
    lines = [f"event: {label}: t = {e.t:.6g} s, {e.kind} ({e.detail})"
             for label, tr in result.runs.items() for e in tr.events]
    return "".join("\n" + line for line in lines)
