"""Benchmark: the continuous-time ideal run against the compiled physics run of a scenario.

Per built-in scenario and control rate (100 Hz, 1 kHz: the rate sets the output grid of the
continuous run and the control period of the physics run), interleaved in this one run
(one untimed round, then ``--repeat`` rounds of a, b, c), CPU clock, best of the rounds:

* ``scipy``     :func:`carsim.simulate.run_continuous`: scipy's DOP853 calling the Python
  law, the law re-evaluated in Python on the grid (the route before the compiled one, and
  the one ``CARSIM_LOOP=python`` keeps);
* ``compiled``  :func:`carsim.fast.continuous.run_continuous_fast`: the DOP853 port and the
  log in numba (the default route, :func:`carsim.fast.dispatch.run_continuous_auto`);
* ``physics``   the compiled MuJoCo run of the same scenario
  (:func:`carsim.fast.dispatch.run_sampled_auto`; checked to be the compiled loop).

The table gives each run's CPU time and the two ratios to the physics run (target of the
compiled one: <= 0.1), with the largest difference between the compiled and scipy's
states. Then (``--threads``) ``--runs`` compiled continuous runs of one scenario on 1 and
2 threads, wall clock: the compiled run releases the GIL.

Usage (``PYTHONPATH=<repo>``)::

    python benchmarks/continuous_speed.py                    # full horizons, best of 3
    python benchmarks/continuous_speed.py --horizon 20 --repeat 5 --threads
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from carsim.experiment import make_physics_plant
from carsim.fast.continuous import run_continuous_fast
from carsim.fast.dispatch import run_sampled_auto
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.simulate import run_continuous


def interleaved(fns: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """``{name: best}`` CPU seconds of round-robin timings (after one untimed round)."""
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeat)):
        for k, fn in fns.items():
            t0 = time.process_time()
            fn()
            times[k].append(time.process_time() - t0)
    return {k: min(v) for k, v in times.items()}


def cases(sc: Scenario) -> dict[str, Callable[[], object]]:
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period)
    plant = make_physics_plant(sc)

    def physics() -> object:
        traj, loop = run_sampled_auto(sc.controller(), plant, *args, "physics")
        if loop != "compiled":
            raise SystemExit(f"the physics run of {sc.name} used the {loop} loop")
        return traj

    return {"scipy": lambda: run_continuous(sc.controller(), *args, "kinematic-continuous"),
            "compiled": lambda: run_continuous_fast(sc.controller(), *args,
                                                    "kinematic-continuous"),
            "physics": physics}


def bench_ratios(names: list[str], horizon: float | None, repeat: int) -> None:
    print(f"## continuous run / compiled physics run (best of {repeat}, CPU clock,"
          f" load {os.getloadavg()[0]:.1f})\n")
    print("| scenario | horizon [s] | control | scipy [s] | compiled [s] | physics [s] |"
          " scipy/physics | **compiled/physics** | max abs state difference |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    worst: list[float] = []
    for name in names:
        for rate in (100.0, 1000.0):
            sc = get_scenario(name).with_(control_period=1.0 / rate)
            if horizon is not None:
                sc = sc.with_(horizon=horizon)
            fns = cases(sc)
            best = interleaved(fns, repeat)
            a, b = fns["scipy"](), fns["compiled"]()
            diff = float(np.abs(a.state - b.state).max())  # type: ignore[attr-defined]
            ratio = best["compiled"] / best["physics"]
            worst.append(ratio)
            label = "1 kHz" if rate >= 1000 else "100 Hz"
            print(f"| {name} | {sc.horizon:g} | {label} | {best['scipy']:.3f} |"
                  f" {best['compiled']:.4f} | {best['physics']:.3f} |"
                  f" {best['scipy'] / best['physics']:.3f} | **{ratio:.3f}** | {diff:.1e} |",
                  flush=True)
    print(f"\nworst compiled/physics: {max(worst):.3f}; median {statistics.median(worst):.3f}")


def bench_threads(name: str, runs: int) -> None:
    sc = get_scenario(name)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "kinematic-continuous")

    def one(_: int) -> object:
        return run_continuous_fast(sc.controller(), *args)

    one(0)
    walls = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        with ThreadPoolExecutor(n) as pool:
            list(pool.map(one, range(runs)))
        walls[n] = time.perf_counter() - t0
    print(f"\n## {runs} compiled continuous runs of {name} (wall clock,"
          f" load {os.getloadavg()[0]:.1f})\n")
    print(f"1 thread {walls[1]:.3f} s, 2 threads {walls[2]:.3f} s:"
          f" speed-up {walls[1] / walls[2]:.2f}x")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    p.add_argument("--horizon", type=float, default=None,
                   help="shorten every run to this horizon [s] (default: the scenario's)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--threads", action="store_true", help="also the 1- vs 2-thread sweep")
    p.add_argument("--runs", type=int, default=16, help="runs of the thread sweep")
    args = p.parse_args(argv)
    bench_ratios(args.scenarios, args.horizon, args.repeat)
    if args.threads:
        bench_threads("figure_eight", args.runs)


if __name__ == "__main__":
    main()
