"""Sweep throughput: runs/s and physics steps/s per core, 1 vs N cores, machinery overhead.

Runs one small sweep (the lane change, both plants, ``--runs`` points of ``--horizon`` s)
three ways and prints:

* serial ``run_row`` calls in this process (no store, no pool): the runs' own rate;
* ``run_sweep`` with 1 worker and with ``--workers`` workers (store, scheduler, pool);
* the per-run cost of the store (insert of a typical row) and of the scheduler (a run that
  does nothing, through the same pool).

Targets: the sweep machinery costs <= 5 % of the runs' own time, and 2 cores give >= 1.85x
one core. The machine's load average is printed too: on a shared machine the scaling
figure measures the neighbours as much as the code.

Usage::

    PYTHONPATH=. python benchmarks/sweep_speed.py [--runs 24] [--horizon 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import functools
import os
import tempfile
import time
from pathlib import Path

from carsim.sweep import canon
from carsim.sweep.command import flatten_row, run_sweep
from carsim.sweep.execute import run_local
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.runrow import run_row
from carsim.sweep.spec import parse_sweep
from carsim.sweep.store import SweepStore


def _noop(scenario: object) -> dict:
    """A run that does nothing: what is left is the scheduler's cost."""
    return {"status": "ok", "metrics": {}}


def sweep_doc(runs: int, horizon: float, tag: str) -> dict:
    return {"name": f"bench_{tag}", "base": "lane_change", "set": {"horizon": horizon},
            "axes": {"physics.latency": {"linspace": [0.0, 0.001 * (runs - 1), runs]}}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--horizon", type=float, default=5.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    spec = parse_sweep(sweep_doc(args.runs, args.horizon, "serial"))
    points = sweep_points(spec)
    steps = sum(round(p.scenario.horizon / p.scenario.physics.timestep) for p in points)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores;"
          f" {len(points)} runs of lane_change, {args.horizon:g} s, both plants")

    run_row(points[0].scenario)  # warm-up: imports and the first model compile
    t0 = time.perf_counter()
    rows = [run_row(p.scenario) for p in points]
    serial = time.perf_counter() - t0
    own = sum(r["wall_time"] for r in rows)
    print(f"serial run_row:     {serial:7.2f} s  {len(points) / serial:6.2f} runs/s"
          f"  {steps / serial:9.0f} physics steps/s (one core, ideal + physics runs)")

    with tempfile.TemporaryDirectory() as tmp:
        walls: dict[int, float] = {}
        cpus: dict[int, float] = {}
        for w in sorted({1, args.workers}):
            s = parse_sweep(sweep_doc(args.runs, args.horizon, f"w{w}"))
            t0 = time.perf_counter()
            c0 = time.process_time()
            run_sweep(s, Path(tmp) / f"w{w}", workers=w, progress_mode="off")
            walls[w] = time.perf_counter() - t0
            driver_cpu = time.process_time() - c0
            with SweepStore(Path(tmp) / f"w{w}" / "sweep.sqlite") as st:
                got = st.rows()
            own_w = sum(r["wall_time"] for r in got)
            cpu_w = sum(r["cpu_time"] for r in got)
            cpus[w] = cpu_w
            machinery = walls[w] * w - own_w
            print(f"run_sweep {w} worker(s): {walls[w]:6.2f} s  {len(points) / walls[w]:6.2f}"
                  f" runs/s  {steps / walls[w] / w:9.0f} physics steps/s per core;"
                  f" machinery {100 * machinery / own_w:5.1f} % of the runs' own wall time"
                  f" ({own_w:.2f} s); runs' CPU {cpu_w:.2f} s"
                  f" ({100 * cpu_w / own_w:.0f} % of their wall time: the rest is waiting for"
                  f" a core), driver CPU {driver_cpu:.2f} s")
        if args.workers > 1:
            n = args.workers
            print(f"speed-up {n} workers vs 1: {walls[1] / walls[n]:.2f}x measured (wall);"
                  f" {cpus[1] / (cpus[n] / n):.2f}x implied by the runs' CPU time if each"
                  " worker had a core of its own (the runs' total CPU divided evenly)")

        # store: inserting a typical row, one transaction each
        text = canon.scenario_json(points[0].scenario)
        flat = [flatten_row(spec, p, r, text) for p, r in zip(points, rows, strict=True)]
        with SweepStore(Path(tmp) / "store.sqlite") as st:
            t0 = time.perf_counter()
            for i, f in enumerate(flat * 4):
                st.insert(dict(f, key=f"{i}"))
            per_insert = (time.perf_counter() - t0) / (4 * len(flat))
        # scheduler: a run that does nothing, through the pool
        scs = [p.scenario for p in points] * 4
        t0 = time.perf_counter()
        for _ in run_local(scs, functools.partial(_noop), "both", args.workers):
            pass
        per_task = (time.perf_counter() - t0) / len(scs)
    mean_own = own / len(points)
    print(f"per run: store insert {1e3 * per_insert:.2f} ms, scheduler (no-op run through"
          f" the pool, incl. its start) {1e3 * per_task:.2f} ms; a run's own time"
          f" {1e3 * mean_own:.0f} ms -> {100 * (per_insert + per_task) / mean_own:.2f} %")


if __name__ == "__main__":
    main()
