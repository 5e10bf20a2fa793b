"""Per-step cost of MujocoPlant against raw ``mj_step`` on the same trajectory.

Both loops drive the car on the same constant command (psi = 0.3, 0.3 m/s): ``raw`` calls
``mujoco.mj_step`` with fixed ctrl from Python, ``plant`` calls ``MujocoPlant.advance`` at
100 Hz and at 1 kHz (optionally with ``diagnostics()`` and ``true_state()`` each period, as
``carsim.simulate.run_sampled`` does). CPU time (``time.process_time``), best of
``--repeat``, so a busy shared machine disturbs it less.

    python benchmarks/bench_plant.py [--steps 20000] [--repeat 5] [--steering linkage]

To compare two versions of carsim, point ``PYTHONPATH`` at each checkout in turn (this
script imports whichever ``carsim`` is importable).
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco

from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.plant import Command


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steering", choices=("servo", "linkage"), default="servo")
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

    rows = {"raw mj_step": raw}
    for period in (0.01, 0.001):
        for log in (False, True):
            label = f"advance {1 / period:.0f} Hz" + (" + diagnostics + true_state" if log else "")
            rows[label] = (lambda period=period, log=log: loop(period, log))
    best = {k: min(f() for _ in range(args.repeat)) for k, f in rows.items()}
    r = best["raw mj_step"]
    print("| loop | us / physics step | physics steps / s | throughput vs raw |\n"
          "|---|---|---|---|")
    for k, v_ in best.items():
        print(f"| {k} | {v_ * 1e6:.2f} | {1.0 / v_:,.0f} | {r / v_:.3f} |")


if __name__ == "__main__":
    main()
