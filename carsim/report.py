"""The report folder of a run: metrics.json, CSVs, plots and video, written whole or not at all."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

import carsim
from carsim.atomic import default_mode
from carsim.console import format_table
from carsim.experiment import RunResult
from carsim.metrics import check_tolerances
from carsim.plots import difference_panels, paper_panels, save_figure

#: File name of each run's CSV in the report folder.
CSV_NAMES = {"kinematic-sampled": "kinematic.csv", "kinematic-continuous": "continuous.csv",
             "physics": "physics.csv"}


def _jsonable(obj: object) -> object:
    if is_dataclass(obj) and not isinstance(obj, type):
        d = {"kind": type(obj).__name__}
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
    }


def metrics_document(result: RunResult) -> dict[str, object]:
    """The content of metrics.json."""
    import mujoco

    checks = check_tolerances(result.scenario.name, result.metrics, result.scenario.tolerances)
    return {
        "carsim_version": carsim.__version__, "mujoco_version": mujoco.__version__,
        "scenario": scenario_record(result),
        "physics_car": result.physics_car,
        "metrics": {k: _jsonable(m.as_dict()) for k, m in result.metrics.items()},
        "checks": [{"metric": c.metric, "value": _jsonable(c.value), "tolerance": c.tolerance,
                    "unit": c.unit, "passed": c.passed} for c in checks],
        "events": {label: [_jsonable(e) for e in tr.events]
                   for label, tr in result.runs.items()},
        "wall_time_s": result.wall_time,
    }


def write_report(result: RunResult, out_dir: str | os.PathLike[str],
                 video: Callable[[Path], object] | None = None) -> Path:
    """Write the report folder of ``result`` to ``out_dir``, atomically.

    Everything is written into a temporary sibling folder which then replaces ``out_dir``,
    so an interrupted run leaves the previous report (or nothing) under that name.

    Parameters
    ----------
    result : RunResult
        The run.
    out_dir : path
        Destination folder (created, or replaced whole).
    video : callable(path), optional
        Writes the video to the given path (``video.mp4`` inside the folder).

    Returns
    -------
    Path
        ``out_dir``.
    """
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        os.chmod(tmp, default_mode(directory=True))
        doc = metrics_document(result)
        (tmp / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
        for label, traj in result.runs.items():
            traj.write_csv(tmp / CSV_NAMES[label])
        title = f"{result.scenario.name}: {result.scenario.description}"
        order = [lbl for lbl in ("kinematic-continuous", "kinematic-sampled", "physics")
                 if lbl in result.runs]
        save_figure(paper_panels([result.runs[lbl] for lbl in order], title),
                    tmp / "paper_panels.png")
        if "physics" in result.runs and "kinematic-sampled" in result.runs:
            save_figure(difference_panels(result.runs["physics"],
                                          result.runs["kinematic-sampled"],
                                          f"{result.scenario.name}: physics minus kinematic"
                                          " (same sampled-data loop)"),
                        tmp / "difference.png")
        if video is not None:
            video(tmp / "video.mp4")
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def summary_table(result: RunResult) -> str:
    """A short plain-text table of the headline metrics and checks."""
    rows = [("metric", "value", "unit")]
    for m in result.metrics.values():
        if m.name.endswith(("_steady_error", "_final_error", "_final_goal_distance",
                            "_max_error")) or m.name.startswith(("max_", "sampling_max",
                                                                 "lateral_slip_max")):
            rows.append((m.name, f"{m.value:.4g}", m.unit))
    checks = check_tolerances(result.scenario.name, result.metrics, result.scenario.tolerances)
    for c in checks:
        verdict = ("PASS" if c.passed else "FAIL") if c.metric in result.metrics else "n/a"
        rows.append((f"check {c.metric} <= {c.tolerance:g}", f"{c.value:.4g}", verdict))
    return format_table(rows, right=(1,))
