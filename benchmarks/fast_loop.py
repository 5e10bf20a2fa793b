"""Benchmark of the compiled closed loop (carsim.fast) against the physics limits.

Every ratio is measured in this one run. Single-process figures are the best of
``--repeat`` interleaved timings (a, b, c, a, b, c, ...) on this process's CPU clock; the
median is in the note, so the noise of a shared machine shows. Per scenario and control
rate:

* ``floor``   straight-ahead ``mj_step(m, d, nstep=N)`` in C (the car driving straight at
  1 m/s with constant ctrl): the cheapest physics step there is;
* ``replay``  ``mujoco.rollout`` of the run's own ``ctrl`` (every physics step, rebuilt from
  the compiled run's logged commands by :func:`carsim.fast.plant.servo_profile`), same model,
  same initial state, same number of steps: the physics limit of this trajectory (the
  solver iterates more while steering). Its end state is checked against the run's;
* ``split replay`` the same ctrl through ``mj_step2`` + ``mj_step1`` called from compiled
  code, without any loop logic (what the compiled loop pays for the physics alone);
* ``python``  ``carsim.simulate.run_sampled`` (the Python loop);
* ``fast``    ``carsim.fast.loop.run_sampled_fast`` (the compiled loop; logs checked
  bit-identical to the Python loop's).

Then the compile cost (subprocesses: an empty numba cache, then a second process reading
the cache), and threads: ``run_sampled_fast`` on 1 and 2 threads, one MujocoPlant (MjModel +
MjData) per thread, wall clock.

Usage::

    python benchmarks/fast_loop.py                  # parking, lane_change; 20 s runs
    python benchmarks/fast_loop.py --horizon 10 --repeat 5
    python benchmarks/fast_loop.py --only threads
    python benchmarks/fast_loop.py --check-baseline /path/baseline_logs.json
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import mujoco  # noqa: E402
from mujoco import rollout  # noqa: E402

from carsim.experiment import make_physics_plant  # noqa: E402
from carsim.fast import loop, mjbind  # noqa: E402
from carsim.fast.plant import servo_profile  # noqa: E402
from carsim.kinematics import CarState  # noqa: E402
from carsim.physics import MujocoPlant, PhysicsConfig  # noqa: E402
from carsim.scenario import Scenario, get_scenario  # noqa: E402
from carsim.simulate import run_sampled  # noqa: E402

SECTIONS = ("loop", "compile", "threads")
#: The straight-ahead start of the floor measurement (driving at 1 m/s).
STRAIGHT = CarState(0.0, 0.0, 0.0, 0.0)
_ARRAYS = ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")


def interleaved(fns: dict[str, Callable[[], object]], repeat: int,
                clock: Callable[[], float] = time.process_time,
                ) -> dict[str, tuple[float, float]]:
    """``{name: (best, median)}`` seconds of round-robin timings."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeat)):
        for k, fn in fns.items():
            t0 = clock()
            fn()
            times[k].append(clock() - t0)
    return {k: (min(v), statistics.median(v)) for k, v in times.items()}


def identical(a: object, b: object) -> bool:
    return (all(np.array_equal(getattr(a, k), getattr(b, k)) for k in _ARRAYS)
            and list(a.signals) == list(b.signals)
            and all(np.array_equal(a.signals[k], b.signals[k]) for k in a.signals)
            and a.events == b.events)


def scenario(name: str, horizon: float, period: float) -> Scenario:
    return get_scenario(name).with_(horizon=horizon, control_period=period)


def run_args(sc: Scenario) -> tuple:
    return (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


# --------------------------------------------------------------------------- single runs


@numba.njit(nogil=True)
def replay_split(mp: int, dp: int, dctrl: np.ndarray, ctrl: np.ndarray) -> None:
    """The recorded ctrl through ``mj_step2`` + ``mj_step1`` from compiled code (no loop)."""
    for k in range(ctrl.shape[0]):
        for i in range(ctrl.shape[1]):
            dctrl[i] = ctrl[k, i]
        mjbind.mj_step2(mp, dp)
        mjbind.mj_step1(mp, dp)


def bench_loop(names: list[str], horizon: float, repeat: int) -> None:
    plant = MujocoPlant(PhysicsConfig())
    m, d = plant.model, plant.data
    print(f"\n## single runs ({horizon:g} s each, best of {repeat}, CPU clock; {load()})\n")
    print("| scenario | control | floor [steps/s] | replay [steps/s] | replay/floor |"
          " split replay/replay | python [steps/s] | python/replay | fast [steps/s] |"
          " fast/replay | fast/python | checks |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for name in names:
        for period, label in ((0.01, "100 Hz"), (0.001, "1 kHz")):
            sc = scenario(name, horizon, period)
            plant = make_physics_plant(sc)
            m, d = plant.model, plant.data
            nsteps = round(sc.horizon / sc.physics.timestep)
            ref = run_sampled(sc.controller(), plant, *run_args(sc))
            fast = loop.run_sampled_fast(sc.controller(), plant, *run_args(sc))
            same_logs = identical(ref, fast)
            q_end = d.qpos.copy()
            # Replay input: ctrl of every physics step, and the state after reset.
            cmds = np.hstack([fast.compensator, fast.inputs])[:-1]
            n = plant.steps_per_period(period)
            ctrl = np.empty((len(cmds) * n, m.nu))
            plant.reset(sc.initial, sc.u1)
            ctrl[:] = d.ctrl
            prof = np.empty((len(cmds) * n, 3))
            arr = loop._plant_arrays(plant)
            servo_profile(arr.pf, cmds, sc.params.M, n, prof)
            ctrl[:, plant._drive] = prof[:, 0]
            ctrl[:, plant._steer_acts[0]] = prof[:, 1]
            ctrl[:, plant._steer_acts[1]] = prof[:, 2]
            spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
            s0 = np.empty(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, s0, spec)
            warm = d.qacc_warmstart.copy()
            out_state = np.empty((1, nsteps, s0.size))
            def floor(plant: MujocoPlant = plant, nsteps: int = nsteps) -> None:
                plant.reset(STRAIGHT, 1.0)
                mujoco.mj_step(plant.model, plant.data, nstep=nsteps)

            def replay(m: mujoco.MjModel = m, d: mujoco.MjData = d, s0: np.ndarray = s0,
                       ctrl: np.ndarray = ctrl, warm: np.ndarray = warm,
                       out: np.ndarray = out_state) -> None:
                rollout.rollout(m, d, s0, ctrl[None], initial_warmstart=warm, state=out)

            def split(sc: Scenario = sc, plant: MujocoPlant = plant,
                      ctrl: np.ndarray = ctrl) -> None:
                plant.reset(sc.initial, sc.u1)
                replay_split(plant.model._address, plant.data._address, plant.data.ctrl, ctrl)

            def python(sc: Scenario = sc, plant: MujocoPlant = plant) -> None:
                run_sampled(sc.controller(), plant, *run_args(sc))

            def compiled(sc: Scenario = sc, plant: MujocoPlant = plant) -> None:
                loop.run_sampled_fast(sc.controller(), plant, *run_args(sc))

            tt = interleaved({"floor": floor, "replay": replay, "split": split,
                              "python": python, "fast": compiled}, repeat)
            replay()
            qadr = 1  # FULLPHYSICS = time, qpos, ...
            same_end = np.array_equal(out_state[0, -1, qadr:qadr + m.nq], q_end)
            rate = {k: nsteps / v[0] for k, v in tt.items()}
            med = {k: v[1] / v[0] for k, v in tt.items()}
            checks = (f"logs {'bit-identical' if same_logs else 'DIFFER'}; replay end"
                      f" {'= run' if same_end else 'DIFFERS'}; median/best"
                      f" {max(med.values()):.2f}")
            print(f"| {name} | {label} | {rate['floor']:,.0f} | {rate['replay']:,.0f} |"
                  f" {rate['replay'] / rate['floor']:.2f} | {rate['split'] / rate['replay']:.2f} |"
                  f" {rate['python']:,.0f} |"
                  f" {rate['python'] / rate['replay']:.2f} | {rate['fast']:,.0f} |"
                  f" {rate['fast'] / rate['replay']:.2f} | {rate['fast'] / rate['python']:.1f}"
                  f" | {checks} |")


# --------------------------------------------------------------------------- compile

_PROBE = """
import time
t0 = time.perf_counter()
from carsim.fast import loop
from carsim.experiment import make_physics_plant
from carsim.scenario import get_scenario
t1 = time.perf_counter()
sc = get_scenario("lane_change").with_(horizon=0.02)
plant = make_physics_plant(sc)
t2 = time.perf_counter()
loop.run_sampled_fast(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                      sc.control_period, "physics")
t3 = time.perf_counter()
print(t1 - t0, t3 - t2)
"""


def bench_compile() -> None:
    print(f"\n## compile cost (fresh processes, wall clock; {load()})\n")
    print("| process | import carsim.fast [s] | first run_sampled_fast [s] |")
    print("|---|---:|---:|")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        for what in ("empty cache (compiles, writes the cache)",
                     "second process (reads the cache)"):
            out = subprocess.run([sys.executable, "-c", _PROBE], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()
            print(f"| {what} | {float(out[0]):.2f} | {float(out[1]):.2f} |")


# --------------------------------------------------------------------------- threads


def _overlap(spans: list[list[tuple[float, float]]]) -> float:
    """Fraction of the time inside the compiled loop during which both threads were in it."""
    def inside(t: float, sp: list[tuple[float, float]]) -> bool:
        return any(a <= t < b for a, b in sp)

    edges = sorted({t for sp in spans for a, b in sp for t in (a, b)})
    both = anyone = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        mid = 0.5 * (a + b)
        n_in = sum(inside(mid, sp) for sp in spans)
        anyone += (b - a) * (n_in > 0)
        both += (b - a) * (n_in == 2)
    return both / anyone if anyone else 0.0


def bench_threads(horizon: float, runs: int, repeat: int) -> None:
    sc = scenario("lane_change", horizon, 0.01)
    nsteps = round(sc.horizon / sc.physics.timestep)
    plants = [make_physics_plant(sc) for _ in range(2)]  # one MjModel + MjData per thread
    serial = loop.run_sampled_fast(sc.controller(), plants[0], *run_args(sc))
    compiled = loop.closed_loop
    spans: dict[int, list[tuple[float, float]]] = {}
    cpu: dict[int, float] = {}

    def timed_loop(*a: object) -> object:  # records when a thread is in compiled code
        t0 = time.perf_counter()
        out = compiled(*a)
        spans.setdefault(threading.get_ident(), []).append((t0, time.perf_counter()))
        return out

    def worker(plant: MujocoPlant, k: int) -> list:
        c0 = time.thread_time()
        out = [loop.run_sampled_fast(sc.controller(), plant, *run_args(sc)) for _ in range(k)]
        cpu[threading.get_ident()] = time.thread_time() - c0
        return out

    def one() -> None:
        worker(plants[0], runs)

    def two() -> None:
        with ThreadPoolExecutor(2) as ex:
            futs = [ex.submit(worker, p, runs // 2) for p in plants]
            results = [r for f in futs for r in f.result()]
        assert all(identical(r, serial) for r in results)

    def floor() -> None:
        p = plants[0]
        p.reset(STRAIGHT, 1.0)
        mujoco.mj_step(p.model, p.data, nstep=nsteps * runs // 4)

    t_floor, t1, t2 = [], [], []
    cpu1, cpu2, overlap = [], [], []
    loop.closed_loop = timed_loop
    try:
        for _ in range(max(1, repeat)):
            for fn, out in ((floor, t_floor), (one, t1)):
                c = time.perf_counter()
                cpu.clear()
                fn()
                out.append(time.perf_counter() - c)
            cpu1.append(sum(cpu.values()))
            spans.clear()
            cpu.clear()
            c = time.perf_counter()
            two()
            t2.append(time.perf_counter() - c)
            cpu2.append(sum(cpu.values()))
            overlap.append(_overlap(list(spans.values())))
    finally:
        loop.closed_loop = compiled
    total = nsteps * runs
    f = total / 4 / min(t_floor)
    r1, r2 = total / min(t1), total / min(t2)
    print(f"\n## threads ({runs} runs of lane_change {horizon:g} s at 100 Hz, best of"
          f" {repeat}, wall clock; {load()})\n")
    print("| threads | steps/s (wall) | vs 1 thread | vs floor (1 core) |"
          " steps per thread-CPU-second |")
    print("|---|---:|---:|---:|---:|")
    print(f"| floor, 1 thread | {f:,.0f} | | 1.00 | |")
    print(f"| 1 | {r1:,.0f} | 1.00 | {r1 / f:.2f} | {total / min(cpu1):,.0f} |")
    print(f"| 2 | {r2:,.0f} | {r2 / r1:.2f} | {r2 / f:.2f} | {total / min(cpu2):,.0f} |")
    print(f"\nBoth threads inside the compiled loop at once: {100 * max(overlap):.0f} % of the"
          " compiled time (0 % if the GIL were held). 2-thread results bit-identical to a"
          " serial run.")


def check_baseline(path: Path) -> int:
    """Fingerprint the compiled loop's physics runs against identical_logs.py's saved file."""
    import hashlib
    import json

    sys.path.insert(0, str(REPO / "benchmarks"))
    from identical_logs import _digest

    from carsim.scenario import SCENARIOS

    saved = json.loads(path.read_text())
    bad = 0
    for name in SCENARIOS:
        sc = get_scenario(name)
        tr = loop.run_sampled_fast(sc.controller(), make_physics_plant(sc), *run_args(sc))
        logs = {k: _digest(getattr(tr, k)) for k in _ARRAYS}
        logs.update({f"signal:{k}": _digest(v) for k, v in sorted(tr.signals.items())})
        logs["events"] = hashlib.sha256(repr(tr.events).encode()).hexdigest()[:16]
        old = saved[name]["physics"]
        diff = [k for k in sorted(set(logs) | set(old)) if logs.get(k) != old.get(k)]
        bad += bool(diff)
        print(f"{name:<13} compiled physics {len(logs):2d} logs "
              + ("bit-identical" if not diff else f"DIFFERS in {', '.join(diff)}"))
    print("all compiled logs bit-identical" if not bad else f"{bad} runs differ")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", default="parking,lane_change")
    p.add_argument("--horizon", type=float, default=20.0, help="run length [s]")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--runs", type=int, default=8, help="runs in the thread benchmark")
    p.add_argument("--only", default=",".join(SECTIONS))
    p.add_argument("--check-baseline", type=Path, metavar="JSON",
                   help="only compare the compiled physics runs of every built-in scenario"
                        " with fingerprints saved by identical_logs.py --save")
    args = p.parse_args(argv)
    if args.check_baseline:
        return check_baseline(args.check_baseline)
    only = args.only.split(",")
    print(f"# carsim.fast benchmark: MuJoCo {mujoco.__version__}, {os.cpu_count()} cores")
    if "loop" in only:
        bench_loop(args.scenarios.split(","), args.horizon, args.repeat)
    if "compile" in only:
        bench_compile()
    if "threads" in only:
        bench_threads(args.horizon, args.runs, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
