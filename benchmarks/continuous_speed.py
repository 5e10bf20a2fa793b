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
2 threads, wall clock (the integration, dense output and law on the grid release the GIL);
and (``--compile``) numba's compile cost of the continuous run in fresh processes.

Usage (``PYTHONPATH=<repo>``)::

    python benchmarks/continuous_speed.py                    # full horizons, best of 3
    python benchmarks/continuous_speed.py --horizon 20 --repeat 5 --threads
    python benchmarks/continuous_speed.py --no-ratios --compile
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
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
    walls, cores = {}, {}
    for n in (1, 2):
        t0, c0 = time.perf_counter(), time.process_time()
        with ThreadPoolExecutor(n) as pool:
            list(pool.map(one, range(runs)))
        walls[n] = time.perf_counter() - t0
        cores[n] = (time.process_time() - c0) / walls[n]
    print(f"\n## {runs} compiled continuous runs of {name} (wall clock,"
          f" load {os.getloadavg()[0]:.1f})\n")
    print(f"1 thread {walls[1]:.3f} s, 2 threads {walls[2]:.3f} s:"
          f" speed-up {walls[1] / walls[2]:.2f}x (cores the process got: {cores[1]:.2f},"
          f" {cores[2]:.2f}; the machine's other load decides the second)")


_PROBE = """
import time
t0, c0 = time.perf_counter(), time.process_time()
from carsim.fast.continuous import run_continuous_fast
from carsim.scenario import get_scenario
t1, c1 = time.perf_counter(), time.process_time()
sc = get_scenario("lane_change").with_(horizon=1.0)
run_continuous_fast(sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon, 0.01, "k")
t2, c2 = time.perf_counter(), time.process_time()
print(t1 - t0, c1 - c0, t2 - t1, c2 - c1)
"""


def bench_compile() -> None:
    """The numba compile of the continuous run in fresh processes: an empty cache, then a
    second process reading it (import, then the first run; wall and CPU seconds)."""
    print(f"\n## compile cost of the compiled continuous run (fresh processes,"
          f" load {os.getloadavg()[0]:.1f})\n")
    print("| process | import [s wall / CPU] | first run [s wall / CPU] |")
    print("|---|---:|---:|")
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        for what in ("empty cache (compiles, writes the cache)",
                     "second process (reads the cache)"):
            out = subprocess.run([sys.executable, "-c", _PROBE], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()
            t = [float(v) for v in out]
            print(f"| {what} | {t[0]:.2f} / {t[1]:.2f} | {t[2]:.2f} / {t[3]:.2f} |")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    p.add_argument("--horizon", type=float, default=None,
                   help="shorten every run to this horizon [s] (default: the scenario's)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--threads", action="store_true", help="also the 1- vs 2-thread sweep")
    p.add_argument("--runs", type=int, default=16, help="runs of the thread sweep")
    p.add_argument("--compile", action="store_true",
                   help="also the numba compile cost (fresh processes, empty cache)")
    p.add_argument("--no-ratios", action="store_true", help="skip the ratio table")
    args = p.parse_args(argv)
    if not args.no_ratios:
        bench_ratios(args.scenarios, args.horizon, args.repeat)
    if args.threads:
        bench_threads("figure_eight", args.runs)
    if args.compile:
        bench_compile()


if __name__ == "__main__":
    main()
