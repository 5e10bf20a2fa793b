"""The four controllers on the paper's circle and the lane change, through every plant.

For each scenario and controller: the tracking errors of the ideal model (sampled loop),
the MuJoCo car and the single-track car, and the pairwise distances between the cars'
paths. Prints Markdown tables (pasted into docs/controllers.md).

    PYTHONPATH=$PWD python benchmarks/controllers_compare.py [scenario ...]
"""

from __future__ import annotations

import sys
import time

from carsim.controllers import ControllerSpec
from carsim.experiment import run_scenario
from carsim.scenario import get_scenario

KINDS = ("dfl", "pure_pursuit", "stanley", "lqr")
PLANTS = ["kinematic", "physics", "single_track"]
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


def table(name: str) -> str:
    """The Markdown table of scenario ``name``: one row per controller [m]."""
    head = "| controller | " + " | ".join(c for c, _ in COLUMNS) + " | loops | wall [s] |"
    rows = [head, "|" + "---|" * (len(COLUMNS) + 3)]
    for kind in KINDS:
        sc = get_scenario(name).with_(control=ControllerSpec(kind))
        t0 = time.perf_counter()
        result = run_scenario(sc, plant=PLANTS)
        wall = time.perf_counter() - t0
        cells = [f"{result.metrics[m].value:.4g}" for _, m in COLUMNS]
        loops = "/".join(sorted(set(result.loops.values())))
        rows.append(f"| {kind} | " + " | ".join(cells) + f" | {loops} | {wall:.0f} |")
    return "\n".join(rows)


def main(names: list[str]) -> None:
    for name in names or ["lane_change", "circle"]:
        sc = get_scenario(name)
        print(f"\n### {name}: {sc.description}\n\nerrors and distances in metres\n")
        print(table(name), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
