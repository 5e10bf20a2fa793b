"""The four controllers on the paper's circle and the lane change, through every plant.

For each scenario and controller: the tracking errors of the ideal model (sampled loop),
the MuJoCo car and the single-track car, and the pairwise distances between the cars'
paths. Prints Markdown tables (pasted into docs/controllers.md).

    PYTHONPATH=$PWD python benchmarks/controllers_compare.py [scenario ...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from carsim.controllers import ControllerSpec
from carsim.experiment import RunFailedError, RunResult, run_scenario
from carsim.scenario import get_scenario

KINDS = ("dfl", "pure_pursuit", "stanley", "lqr")
PLANTS = ["kinematic", "physics", "single_track"]
#: The start's offset is gone after this time [s] (distances after it leave the start out).
SETTLED = 10.0
#: (column title, metric name) of the tables.
COLUMNS = (
    ("kin RMS", "kinematic_rms_error"), ("MuJoCo RMS", "physics_rms_error"),
    ("ST RMS", "single_track_rms_error"),
    ("kin steady", "kinematic_steady_error"), ("MuJoCo steady", "physics_steady_error"),
    ("ST steady", "single_track_steady_error"),
    ("kin–MuJoCo", "max_trajectory_distance"),
    ("kin–ST", "kinematic_vs_single_track_max_trajectory_distance"),
    ("MuJoCo–ST", "physics_vs_single_track_max_trajectory_distance"),
)


def settled_distance(result: RunResult, a: str, b: str) -> str:
    """Largest distance between runs ``a`` and ``b`` from :data:`SETTLED` on [m] (text)."""
    if result.failure is not None or a not in result.runs or b not in result.runs:
        return "—"
    ra, rb = result.runs[a], result.runs[b]
    keep = ra.t >= SETTLED
    return f"{np.max(np.hypot(ra.x - rb.x, ra.y - rb.y)[keep]):.3g}"


def metric(result: RunResult, name: str) -> str:
    """The metric ``name`` as text, ``—`` where its run did not complete."""
    m = result.metrics.get(name)
    return "—" if m is None else f"{m.value:.3g}"


def table(name: str) -> None:
    """Print the Markdown table of scenario ``name``: one row per controller."""
    print("| controller | " + " | ".join(c for c, _ in COLUMNS)
          + f" | kin–MuJoCo, t ≥ {SETTLED:g} s | kin–ST, t ≥ {SETTLED:g} s"
          " | peak speed [m/s] | peak steering rate [rad/s] | loops | wall [s] | note |")
    print("|" + "---|" * (len(COLUMNS) + 8))
    for kind in KINDS:
        sc = get_scenario(name).with_(control=ControllerSpec(kind))
        t0 = time.perf_counter()
        try:
            result = run_scenario(sc, plant=PLANTS, keep_partial=True)
            note = ""
        except RunFailedError as exc:
            result = exc.result
            assert result.failure is not None
            err = result.failure.error
            note = f"{result.failure.plant} failed: {str(err).split(': ', 1)[-1]}"
        wall = time.perf_counter() - t0
        kin = result.runs["kinematic-sampled"]
        cells = [metric(result, m) for _, m in COLUMNS]
        cells += [settled_distance(result, "kinematic-sampled", "physics"),
                  settled_distance(result, "kinematic-sampled", "single_track"),
                  f"{np.max(np.abs(kin.u1)):.3g}", f"{np.max(np.abs(kin.u2)):.3g}"]
        loops = "/".join(sorted(set(result.loops.values())))
        print(f"| {kind} | " + " | ".join(cells) + f" | {loops} | {wall:.0f} | {note} |",
              flush=True)


def main(names: list[str]) -> None:
    for name in names or ["lane_change", "circle"]:
        sc = get_scenario(name)
        print(f"\n### {name}: {sc.description}\n\nerrors and distances in metres; kin = ideal"
              " model (sampled loop), ST = single-track car\n", flush=True)
        table(name)


if __name__ == "__main__":
    main(sys.argv[1:])
