"""Instructions of the compiled closed loop against its replay limit, counted by callgrind.

Wall and CPU clocks on a shared machine swing by tens of percent between runs (other
tenants); instruction counts do not: ``valgrind --tool=callgrind`` counts the instructions
executed, the same for the same binary and inputs whatever else runs. This script runs
itself under callgrind with instrumentation off (imports and numba's cache load run
uninstrumented), then, per built-in scenario and control rate, switches it on around one
compiled run (:func:`carsim.fast.loop.run_sampled_fast`, the whole call: Python set-up,
compiled loop, log assembly) and around the ``mujoco.rollout`` replay of the same run's
``ctrl`` (as in ``benchmarks/fast_loop.py``), both with MuJoCo's profiling timers off, and
prints instructions per physics step and their ratio.

Instructions are not time (a libm call retires fewer instructions per cycle than MuJoCo's
dense loops, page faults cost cycles but few instructions), so this complements the
timings of ``benchmarks/fast_loop.py``; it does not replace them.

Usage (carsim as installed, or ``PYTHONPATH=<repo>``; ~5 min)::

    python benchmarks/fast_loop_instructions.py [--horizon 1.0] [--scenarios parking,circle]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_INNER = "CARSIM_CALLGRIND_INNER"


def _outer(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, **{_INNER: tmp})
        cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no",
               f"--callgrind-out-file={tmp}/cg.out", sys.executable, __file__, *argv]
        try:
            return subprocess.run(cmd, env=env, stderr=subprocess.DEVNULL).returncode
        except FileNotFoundError:
            print("valgrind is not installed (Debian: apt-get install valgrind)",
                  file=sys.stderr)
            return 2


def _total(path: Path) -> int:
    """The ``totals:`` line of a callgrind dump (its ``summary:`` line is 0 after a zeroing)."""
    for line in reversed(path.read_text().splitlines()):
        if line.startswith("totals:"):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {path}")


def _inner(argv: list[str], tmp: Path) -> int:
    import mujoco
    import numpy as np
    from mujoco import rollout

    sys.path.insert(0, str(Path(__file__).resolve().parent))

    from fast_loop import replay_input  # type: ignore[import-not-found]

    from carsim.experiment import make_physics_plant
    from carsim.fast import loop, mjbind
    from carsim.physics import MujocoPlant
    from carsim.scenario import SCENARIOS, Scenario, get_scenario

    p = argparse.ArgumentParser()
    p.add_argument("--horizon", type=float, default=1.0)
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = p.parse_args(argv)
    pid = str(os.getpid())
    dumps = 0

    def counted(fn: object) -> int:
        """Instructions of ``fn()``: instrumentation on around it, then a dump of the counts."""
        nonlocal dumps
        subprocess.run(["callgrind_control", "-z", pid], check=True, capture_output=True)
        subprocess.run(["callgrind_control", "-i", "on", pid], check=True, capture_output=True)
        fn()  # type: ignore[operator]
        subprocess.run(["callgrind_control", "-i", "off", pid], check=True,
                       capture_output=True)
        subprocess.run(["callgrind_control", "-d", pid], check=True, capture_output=True)
        dumps += 1
        return _total(tmp / f"cg.out.{dumps}")

    print(f"# instructions per physics step (callgrind), {args.horizon:g} s runs, MuJoCo"
          f" {mujoco.__version__}; MuJoCo's timers off in both\n")
    print("| scenario | control | compiled run [instr/step] | replay [instr/step] |"
          " **replay / compiled** | compiled - replay [instr/step] |")
    print("|---|---|---:|---:|---:|---:|")
    for name in args.scenarios.split(","):
        for period, label in ((0.01, "100 Hz"), (0.001, "1 kHz")):
            sc = get_scenario(name).with_(horizon=args.horizon, control_period=period)
            plant = make_physics_plant(sc)
            m, d = plant.model, plant.data
            run = (sc.initial, sc.u1, sc.p1, sc.horizon, period, "physics")
            fast = loop.run_sampled_fast(sc.controller(), plant, *run)
            ctrl, s0, warm = replay_input(sc, plant, fast)
            out = np.empty((1, len(ctrl), s0.size))

            def replay(m: mujoco.MjModel = m, d: mujoco.MjData = d, s0: np.ndarray = s0,
                       ctrl: np.ndarray = ctrl, warm: np.ndarray = warm,
                       out: np.ndarray = out) -> None:
                with mjbind.timers_paused():
                    rollout.rollout(m, d, s0, ctrl[None], initial_warmstart=warm, state=out)

            def compiled(sc: Scenario = sc, plant: MujocoPlant = plant,
                         run: tuple = run) -> None:
                loop.run_sampled_fast(sc.controller(), plant, *run)

            replay()
            steps = len(ctrl)
            c, r = counted(compiled) / steps, counted(replay) / steps
            print(f"| {name} | {label} | {c:,.0f} | {r:,.0f} | **{r / c:.3f}** |"
                  f" {c - r:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    inner = os.environ.get(_INNER)
    sys.exit(_inner(sys.argv[1:], Path(inner)) if inner else _outer(sys.argv[1:]))
