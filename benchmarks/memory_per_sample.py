"""Peak memory per logged sample of each plant, against carsim.preflight's estimate.

Each measurement is a fresh process that runs ``lane_change`` at one horizon through one
plant and writes its report (CSV and plots, no video); the slope of the peak resident set
size between two horizons is the memory per sample. Prints the measured figures next to
:attr:`carsim.roster.RunKind.bytes_per_sample`.

    PYTHONPATH=$PWD python benchmarks/memory_per_sample.py [--short 40] [--long 200]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, sys, tempfile
from carsim.experiment import run_scenario
from carsim.report import write_report
from carsim.scenario import get_scenario
sc = get_scenario("lane_change").with_(horizon=float(sys.argv[2]))
result = run_scenario(sc, sys.argv[1])
write_report(result, tempfile.mkdtemp() + "/rep")
print(json.dumps({"rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "samples": len(result.runs[next(iter(result.runs))].t)}))
"""


def peak(plant: str, horizon: float) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", CHILD, plant, str(horizon)], check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir()).stdout
    doc = json.loads(out.strip().splitlines()[-1])
    return doc["rss"], doc["samples"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--short", type=float, default=40.0, help="short horizon [s]")
    p.add_argument("--long", type=float, default=200.0, help="long horizon [s]")
    args = p.parse_args()
    from carsim.roster import ROSTER

    print(f"{'plant':<10} {'samples':>16} {'peak RSS [MB]':>16} {'measured B/sample/run':>22}"
          f" {'estimate':>9}")
    for plant in ROSTER.names():
        (r0, n0), (r1, n1) = peak(plant, args.short), peak(plant, args.long)
        runs = ROSTER[plant].runs
        per = (r1 - r0) / (n1 - n0) / len(runs)
        est = sum(r.bytes_per_sample for r in runs) / len(runs)
        print(f"{plant:<10} {n0:>7} -> {n1:<7} {r0 / 1e6:>7.0f} -> {r1 / 1e6:<6.0f}"
              f" {per:>22.0f} {est:>9.0f}")


if __name__ == "__main__":
    main()
