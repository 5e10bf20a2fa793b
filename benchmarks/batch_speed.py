"""Speed-up of ``carsim.batch.run_batch`` over running the same scenarios one by one.

The batch is ``--count`` lane changes of ``--horizon`` seconds with measurement noise, one
seed each, through both plants. Every round times, in this order: the serial runs, a
``run_batch`` that starts its own pool, a ``run_batch`` on a reused ``BatchPool`` (wall
clock; each worker keeps its MuJoCo model and resets it between runs), and the same pool
building the model for every run (``model per run``: what ``run_batch`` did before its
workers kept their plants; :func:`carsim.batch.iter_batch` with ``run_scenario`` as its
run); the first ``run_batch`` of the process (fork server start and imports included) is
timed once on its own. Every batch is checked bit for bit against the serial results.
Prints the best and the median of the rounds, and the speed-up ``serial / batch`` of each.

Usage::

    PYTHONPATH=$PWD python benchmarks/batch_speed.py [--count 8] [--horizon 10] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial

import numpy as np

from carsim.batch import BatchPool, iter_batch, run_batch
from carsim.experiment import RunResult, run_scenario
from carsim.scenario import Scenario, get_scenario

#: Measurement noise of the batch's runs (x, y, theta, psi) [m, m, rad, rad].
NOISE_STD = (0.002, 0.002, 0.001, 0.001)


def scenarios(count: int, horizon: float) -> list[Scenario]:
    base = get_scenario("lane_change").with_(horizon=horizon)
    noisy = replace(base.physics, noise_std=NOISE_STD)
    return [base.with_(name=f"lane_change[seed={s}]", physics=replace(noisy, seed=s))
            for s in range(count)]


def same(a: Sequence[RunResult], b: Sequence[RunResult]) -> None:
    for ra, rb in zip(a, b, strict=True):
        assert ra.scenario == rb.scenario
        for label, tra in ra.runs.items():
            np.testing.assert_array_equal(tra.state, rb.runs[label].state)
            np.testing.assert_array_equal(tra.inputs, rb.runs[label].inputs)


def timed(fn: Callable[[], list[RunResult]]) -> tuple[float, list[RunResult]]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=8, help="scenarios in the batch")
    p.add_argument("--horizon", type=float, default=10.0, help="length of each run [s]")
    p.add_argument("--rounds", type=int, default=3, help="timed rounds")
    p.add_argument("--workers", type=int, default=2, help="batch workers")
    args = p.parse_args()
    scs = scenarios(args.count, args.horizon)
    w = args.workers

    t_cold, cold = timed(lambda: run_batch(scs, workers=w))
    rows: dict[str, list[float]] = {"serial": [], "new pool": [], "reused pool": [],
                                    "model per run": []}

    def rebuilt(pool: BatchPool) -> list[RunResult]:
        done = dict(iter_batch(scs, pool=pool, run=partial(run_scenario, plant=None)))
        return [done[i] for i in range(len(scs))]

    with BatchPool(w) as pool:
        run_batch(scs[:w], pool=pool)  # start the workers
        for _ in range(args.rounds):
            t, serial = timed(lambda: [run_scenario(sc) for sc in scs])
            rows["serial"].append(t)
            t, out = timed(lambda: run_batch(scs, workers=w))
            same(serial, out)
            rows["new pool"].append(t)
            t, out = timed(lambda: run_batch(scs, pool=pool))
            same(serial, out)
            rows["reused pool"].append(t)
            t, out = timed(lambda: rebuilt(pool))
            same(serial, out)
            rows["model per run"].append(t)
    same(serial, cold)

    ser = statistics.median(rows["serial"])
    print(f"{args.count} x lane_change {args.horizon:g} s, plant both, {w} workers,"
          f" {args.rounds} rounds (wall clock; results bit-identical to serial)")
    print(f"{'':14}{'best [s]':>10}{'median [s]':>12}{'speed-up':>10}")
    for name, ts in rows.items():
        med = statistics.median(ts)
        print(f"{name:14}{min(ts):10.3f}{med:12.3f}{ser / med:10.2f}")
    print(f"{'first pool':14}{t_cold:10.3f}{'':12}{ser / t_cold:10.2f}"
          "  (single timing, fork server start included)")


if __name__ == "__main__":
    main()
