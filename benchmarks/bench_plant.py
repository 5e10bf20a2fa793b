"""Per-step cost of MujocoPlant against raw ``mj_step`` on the same trajectory.

The open-loop rows drive the car on the same constant command (psi = 0.3, 0.3 m/s):
``raw`` calls ``mujoco.mj_step`` with fixed ctrl from Python, ``advance`` calls
``MujocoPlant.advance`` at 100 Hz and at 1 kHz (optionally with ``diagnostics()`` and
``true_state()`` each period, as ``carsim.simulate.run_sampled`` does). The closed-loop rows
run ``run_sampled`` (controller + plant + logging) on the ``lane_change`` scenario cut to
``--horizon``. CPU time (``time.process_time``), best of ``--repeat``, so a busy shared
machine disturbs it less. The ``call:`` rows time the per-period methods on their own
(``timeit`` on CPU time, best of ``40 x --repeat`` runs of 500 calls).

    python benchmarks/bench_plant.py [--steps 20000] [--repeat 5] [--steering linkage]
    python benchmarks/bench_plant.py --json        # one JSON object {row: s per step}

The script imports whichever ``carsim`` is importable, so ``PYTHONPATH=/other/checkout``
measures another version with the same script (``benchmarks/ab_plant.py`` alternates two).
"""

from __future__ import annotations

import argparse
import json
import math
import time
import timeit
from collections.abc import Callable

import mujoco

from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.plant import Command
from carsim.scenario import get_scenario
from carsim.simulate import run_sampled


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000, help="physics steps per open-loop row")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steering", choices=("servo", "linkage"), default="servo")
    ap.add_argument("--horizon", type=float, default=10.0,
                    help="closed-loop rows: lane_change cut to this many seconds (0: skip)")
    ap.add_argument("--json", action="store_true", help="print {row: CPU s per step} only")
    args = ap.parse_args()
    p = MujocoPlant(PhysicsConfig(steering=args.steering))
    m, d = p.model, p.data
    M, psi, v = p.params.M, 0.3, 0.3
    cmd = Command(0.0, v, 0.0, 0.0, math.atanh(psi / M), 0.0, M)
    n = args.steps

    def raw() -> float:
        p.reset(CarState(0.0, 0.0, 0.0, psi), v)
        step = mujoco.mj_step
        t = time.process_time()
        for _ in range(n):
            step(m, d)
        return (time.process_time() - t) / n

    def loop(period: float, log: bool) -> float:
        p.reset(CarState(0.0, 0.0, 0.0, psi), v)
        k = round(period / p.timestep)
        t = time.process_time()
        for _ in range(n // k):
            p.advance(cmd, period)
            if log:
                p.diagnostics()
                p.true_state()
        return (time.process_time() - t) / n

    def closed(period: float) -> float:
        sc = get_scenario("lane_change").with_(horizon=args.horizon, control_period=period)
        steps = round(sc.horizon / p.timestep)
        t = time.process_time()
        run_sampled(sc.controller(), p, sc.initial, sc.u1, sc.p1, sc.horizon,
                    sc.control_period, "physics")
        return (time.process_time() - t) / steps

    rows: dict[str, Callable[[], float]] = {"raw mj_step": raw}
    for period in (0.01, 0.001):
        for log in (False, True):
            label = f"advance {1 / period:.0f} Hz" + (" + diagnostics + true_state" if log else "")
            rows[label] = (lambda period=period, log=log: loop(period, log))
    if args.horizon > 0.0:
        for period in (0.01, 0.001):
            rows[f"closed loop {1 / period:.0f} Hz (run_sampled, lane_change)"] = (
                lambda period=period: closed(period))
    best = {k: min(f() for _ in range(args.repeat)) for k, f in rows.items()}
    # Per-period work on its own, in short timeit runs (the best of many is robust to load).
    # _finish (checks + measurement after the steps of a period) is private, but every
    # version of the plant has it.
    p.reset(CarState(0.0, 0.0, 0.0, psi), v)
    p.advance(cmd, 0.01)
    calls = {"call: true_state": p.true_state, "call: diagnostics": p.diagnostics,
             "call: _finish": lambda: p._finish(cmd, 0)}
    for k, f in calls.items():
        best[k] = min(timeit.repeat(f, timer=time.process_time, number=500,
                                    repeat=40 * args.repeat)) / 500
    if args.json:
        print(json.dumps(best))
        return
    r = best["raw mj_step"]
    print("| loop | us / physics step (call: us / call) | physics steps / s |"
          " throughput vs raw |\n|---|---|---|---|")
    for k, v_ in best.items():
        if k.startswith("call:"):
            print(f"| {k} | {v_ * 1e6:.2f} | - | - |")
        else:
            print(f"| {k} | {v_ * 1e6:.2f} | {1.0 / v_:,.0f} | {r / v_:.3f} |")


if __name__ == "__main__":
    main()
