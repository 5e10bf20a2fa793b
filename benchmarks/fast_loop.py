"""Benchmark of the compiled closed loop (carsim.fast) against the physics limits.

Every ratio is measured in this one run; the load average is printed with each table (the
machine may be shared). Single-run figures are the best of ``--repeat`` interleaved
timings (a, b, c, a, b, c, ... after one untimed round) on this process's CPU clock; the
worst median/best ratio is in the checks column, so the noise shows. Per built-in scenario
and control rate (100 Hz, 1 kHz), runs of ``--horizon`` seconds:

* ``floor``   straight-ahead ``mj_step(m, d, nstep=N)`` in C (the car driving straight at
  1 m/s with constant ctrl): the cheapest physics step there is;
* ``replay``  ``mujoco.rollout`` of the run's own ``ctrl`` (every physics step, rebuilt from
  the compiled run's logged commands by :func:`carsim.fast.plant.servo_profile`), same model,
  same initial state, same number of steps: the physics limit of this trajectory (the
  solver iterates more while steering). Its end state is checked against the run's;
* MuJoCo's profiling timers: the compiled loop runs with them off
  (:func:`carsim.fast.mjbind.timers_paused`); ``floor``, ``replay`` and ``split replay``
  are measured the same way (like for like), and ``replay, timers on`` is the replay as the
  bindings run it by default (every stage of every step reads the clock). The Python loop
  runs with the timers on, as it does in carsim;
* ``split replay`` the same ctrl through ``mj_step2`` + ``mj_step1`` called from compiled
  code, without any loop logic (what the compiled loop pays for the physics alone);
* ``python``  ``carsim.simulate.run_sampled`` (the Python loop);
* ``fast``    ``carsim.fast.loop.run_sampled_fast`` (the compiled loop; logs checked
  bit-identical to the Python loop's);
* ``kin/phys`` the compiled kinematic sampled run (:mod:`carsim.fast.kinematic`) over the
  compiled physics run, in time.

Then (section ``speed``) a point of the built-in ``speed`` sweep (``--speed-scale``,
default circle_tight at 10x: a :class:`~carsim.sweep.timescale.TimeScaledReference`) on
the Python and the compiled loops, run by run and as the sweep runs the point
(``run_scenario``, both plants, CPU clock); and the whole ``carsim sweep speed --dry-run``
CPU estimate against the CPU time of the sweep's runs, under ``CARSIM_LOOP=python`` and
with the compiled loops.

Then (section ``tyres``) the compiled loop with MuJoCo's contact tyres against magic-formula
tyres (``[physics] tyre = "magic_formula"``) on the paper car, per physics step, and the
compiled tyre step alone (:func:`carsim.fast.plant.tyre_step`, four wheels) as a share of a
magic-formula physics step (target: at most 15 %), timed two ways over ``--tyre-calls``
calls: on the run's final state (the step repeated on one state), and on the states the
step met along the Python loop's run of the same scenario (every ``TYRE_SNAPSHOT_EVERY``-th
step's inputs after ``mj_step1``, relaxed slips included, each call reading a snapshot in
place), the states the MF step it is divided by is the mean over. The first repeats one
state and chains the calls through the relaxed slips, as the loop does; the second resets
the slips per call, so consecutive calls may overlap in the CPU a little: it can read low.
The difference of the two loop columns is not the tyre's cost: the magic-formula car's tyre
contacts are frictionless (``condim = 1``), so its solver has fewer rows to solve. The logs
of both loops are checked bit-identical.

Then the numba compile cost (subprocesses: an empty numba cache, a second process reading
it, a magic-formula run compiling its loop variant into it; ``--compile-repeat`` empty
caches, wall and CPU seconds), and a sweep of ``--runs`` physics runs through
``run_batch(..., "physics")``: threads backend on 1 and 2 threads and the process backend
on 2 workers, wall clock, against the floor on one core (logs checked bit-identical to
serial runs).

Usage (carsim as installed, or ``PYTHONPATH=<repo>``)::

    python benchmarks/fast_loop.py                         # everything: a few minutes
    python benchmarks/fast_loop.py --horizon 10 --repeat 5 --only loop
    python benchmarks/fast_loop.py --only sweep --runs 64 --sweep-horizon 5
    python benchmarks/fast_loop.py --only speed --speed-scale 10 --repeat 5
    python benchmarks/fast_loop.py --only tyres --horizon 10 --repeat 5
    python benchmarks/fast_loop.py --check-baseline /path/baseline_logs.json
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numba
import numpy as np
from mujoco import rollout

from carsim.batch import run_batch
from carsim.experiment import make_physics_plant
from carsim.fast import loop, mjbind
from carsim.fast.jit import jit_loop
from carsim.fast.kinematic import run_kinematic_fast
from carsim.fast.plant import servo_profile, tyre_step
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarState
from carsim.physics import MujocoPlant
from carsim.physics.loop_view import loop_constants
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.simulate import run_sampled
from carsim.trajectory import Trajectory

SECTIONS = ("loop", "compile", "sweep", "speed", "tyres")
#: The straight-ahead start of the floor measurement (driving at 1 m/s).
STRAIGHT = CarState(0.0, 0.0, 0.0, 0.0)
_ARRAYS = ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")
#: Section tyres: the tyre step's inputs are kept every this many physics steps of a run.
TYRE_SNAPSHOT_EVERY = 20


def interleaved(fns: dict[str, Callable[[], object]], repeat: int,
                clock: Callable[[], float] = time.process_time,
                ) -> dict[str, tuple[float, float]]:
    """``{name: (best, median)}`` seconds of round-robin timings (after one untimed round)."""
    for fn in fns.values():
        fn()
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
def straight_steps(mp: int, dp: int, n: int) -> None:
    """``n`` physics steps from compiled code with the controls as they are (GIL released)."""
    for _ in range(n):
        mjbind.mj_step2(mp, dp)
        mjbind.mj_step1(mp, dp)


@numba.njit(nogil=True)
def replay_split(mp: int, dp: int, dctrl: np.ndarray, ctrl: np.ndarray) -> None:
    """The recorded ctrl through ``mj_step2`` + ``mj_step1`` from compiled code (no loop)."""
    for k in range(ctrl.shape[0]):
        for i in range(ctrl.shape[1]):
            dctrl[i] = ctrl[k, i]
        mjbind.mj_step2(mp, dp)
        mjbind.mj_step1(mp, dp)


def replay_input(sc: Scenario, plant: MujocoPlant,
                 run: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ctrl, state, warmstart)`` of the ``rollout`` replay of a compiled ``run`` of ``sc``.

    ``ctrl`` (steps, nu): the actuator controls of every physics step, rebuilt from the
    run's logged commands (:func:`carsim.fast.plant.servo_profile`); ``state``: the full
    physics state after :meth:`MujocoPlant.reset` (left so), and ``warmstart`` its
    ``qacc_warmstart``.
    """
    m, d = plant.model, plant.data
    cmds = np.hstack([run.compensator, run.inputs])[:-1]
    n = plant.steps_per_period(sc.control_period)
    ctrl = np.empty((len(cmds) * n, m.nu))
    plant.reset(sc.initial, sc.u1)
    ctrl[:] = d.ctrl
    prof = np.empty((len(cmds) * n, 3))
    servo_profile(loop.plant_arrays(plant).pc, cmds, sc.params.M, n, prof)
    c = loop_constants(plant)
    ctrl[:, c.drive_actuator] = prof[:, 0]
    ctrl[:, c.steer_actuators[0]] = prof[:, 1]
    ctrl[:, c.steer_actuators[-1]] = prof[:, 2]  # one column servo: the same target
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    return ctrl, s0, d.qacc_warmstart.copy()


def bench_loop(names: list[str], horizon: float, repeat: int,
               rates: tuple[float, ...] = (100.0, 1000.0)) -> None:
    print(f"\n## single runs ({horizon:g} s each, best of {repeat}, CPU clock; {load()})\n")
    print("Rates in physics steps per CPU-second; every ratio from this one run. floor, replay"
          " and split replay with MuJoCo's timers off, as the compiled loop runs; 'replay,"
          " timers on': the bindings' default. kin/phys: the compiled kinematic sampled run's"
          " time over the compiled physics run's.\n")
    print("| scenario | control | floor [steps/s] | replay [steps/s] | replay/floor |"
          " split replay/replay | python [steps/s] | python/replay | fast [steps/s] |"
          " **fast/replay** | fast/(replay, timers on) | fast/python | kin/phys | checks |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for name in names:
        for rate in rates:
            period = 1.0 / rate
            label = f"{rate / 1000:g} kHz" if rate >= 1000 else f"{rate:g} Hz"
            sc = scenario(name, horizon, period)
            plant = make_physics_plant(sc)
            m, d = plant.model, plant.data
            nsteps = round(sc.horizon / sc.physics.timestep)
            ref = run_sampled(sc.controller(), plant, *run_args(sc))
            fast = loop.run_sampled_fast(sc.controller(), plant, *run_args(sc))
            same_logs = identical(ref, fast)
            q_end = d.qpos.copy()
            ctrl, s0, warm = replay_input(sc, plant, fast)
            out_state = np.empty((1, nsteps, s0.size))
            def floor(plant: MujocoPlant = plant, nsteps: int = nsteps) -> None:
                plant.reset(STRAIGHT, 1.0)
                with mjbind.timers_paused():
                    mujoco.mj_step(plant.model, plant.data, nstep=nsteps)

            def replay_timers(m: mujoco.MjModel = m, d: mujoco.MjData = d,
                              s0: np.ndarray = s0, ctrl: np.ndarray = ctrl,
                              warm: np.ndarray = warm, out: np.ndarray = out_state) -> None:
                rollout.rollout(m, d, s0, ctrl[None], initial_warmstart=warm, state=out)

            def replay(fn: Callable[[], None] = replay_timers) -> None:
                with mjbind.timers_paused():
                    fn()

            def split(sc: Scenario = sc, plant: MujocoPlant = plant,
                      ctrl: np.ndarray = ctrl) -> None:
                plant.reset(sc.initial, sc.u1)
                with mjbind.timers_paused():
                    replay_split(plant.model._address, plant.data._address, plant.data.ctrl,
                                 ctrl)

            def python(sc: Scenario = sc, plant: MujocoPlant = plant) -> None:
                run_sampled(sc.controller(), plant, *run_args(sc))

            def compiled(sc: Scenario = sc, plant: MujocoPlant = plant) -> None:
                loop.run_sampled_fast(sc.controller(), plant, *run_args(sc))

            def kinematic(sc: Scenario = sc) -> None:
                run_kinematic_fast(sc.controller(), KinematicPlant(sc.params), sc.initial,
                                   sc.u1, sc.p1, sc.horizon, sc.control_period, "k")

            tt = interleaved({"floor": floor, "replay": replay, "replay_timers": replay_timers,
                              "split": split, "python": python, "fast": compiled,
                              "kin": kinematic}, repeat)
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
                  f" **{rate['fast'] / rate['replay']:.2f}** |"
                  f" {rate['fast'] / rate['replay_timers']:.2f} |"
                  f" {rate['fast'] / rate['python']:.1f}"
                  f" | {tt['kin'][0] / tt['fast'][0]:.3f} | {checks} |")


# --------------------------------------------------------------------------- compile

_PROBE = """
import dataclasses, sys, time
w0, c0 = time.perf_counter(), time.process_time()
from carsim.fast import loop
from carsim.experiment import make_physics_plant
from carsim.scenario import get_scenario
w1, c1 = time.perf_counter(), time.process_time()
sc = get_scenario("lane_change").with_(horizon=0.02)
if sys.argv[1] == "magic_formula":
    sc = sc.with_(physics=dataclasses.replace(sc.physics, tyre="magic_formula"))
plant = make_physics_plant(sc)
w2, c2 = time.perf_counter(), time.process_time()
loop.run_sampled_fast(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                      sc.control_period, "physics")
w3, c3 = time.perf_counter(), time.process_time()
print(w1 - w0, c1 - c0, w3 - w2, c3 - c2)
"""
#: The processes of the compile section: (label, tyre model of the run, fresh cache).
_COMPILE_PROCESSES = (
    ("empty cache (compiles, writes the cache)", "contact", True),
    ("second process (reads the cache)", "contact", False),
    ("magic-formula tyres, same cache (compiles their variant)", "magic_formula", False),
)


def bench_compile(repeat: int) -> None:
    """Fresh processes, each cache made empty ``repeat`` times: wall and CPU seconds."""
    print(f"\n## compile cost (fresh processes, {repeat} empty caches; {load()} at start)\n")
    print("Each row: min-max over the repeats; CPU = the process's own CPU time (less"
          " disturbed by other tenants than the wall clock).\n")
    print("| process | import carsim.fast wall [s] | first run_sampled_fast wall [s] |"
          " first run CPU [s] |")
    print("|---|---:|---:|---:|")
    env = dict(os.environ)
    got: dict[str, list[list[float]]] = {label: [] for label, _, _ in _COMPILE_PROCESSES}
    for _ in range(max(1, repeat)):
        with tempfile.TemporaryDirectory() as cache:
            env["NUMBA_CACHE_DIR"] = cache
            for label, tyre, _ in _COMPILE_PROCESSES:
                out = subprocess.run([sys.executable, "-c", _PROBE, tyre], env=env,
                                     check=True, capture_output=True, text=True).stdout
                got[label].append([float(v) for v in out.split()])

    def span(values: list[float]) -> str:
        lo, hi = min(values), max(values)
        return f"{lo:.2f}" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f}-{hi:.2f}"

    for label, rows in got.items():
        cols = list(zip(*rows, strict=True))
        print(f"| {label} | {span(list(cols[0]))} | {span(list(cols[2]))} |"
              f" {span(list(cols[3]))} |")
    print(f"\n({load()} at the end)")


# --------------------------------------------------------------------------- sweep


def sweep_scenarios(runs: int, horizon: float) -> list[Scenario]:
    """``runs`` lane changes of ``horizon`` s at 100 Hz, each with its own speed."""
    base = get_scenario("lane_change").with_(horizon=horizon)
    return [base.with_(name=f"lc{i}", u1=base.u1 * (0.9 + 0.2 * i / runs))
            for i in range(runs)]


def bench_sweep(horizon: float, runs: int, repeat: int) -> None:
    scs = sweep_scenarios(runs, horizon)
    steps = sum(round(sc.horizon / sc.physics.timestep) for sc in scs)
    plant = make_physics_plant(scs[0])
    serial = [r.runs["physics"] for r in run_batch(scs, "physics", workers=1)]

    def floor_timers() -> None:  # the same number of straight-ahead steps, one core
        plant.reset(STRAIGHT, 1.0)
        mujoco.mj_step(plant.model, plant.data, nstep=steps)

    def floor() -> None:  # the same, MuJoCo's timers off as in the compiled loop
        with mjbind.timers_paused():
            floor_timers()

    plant2 = make_physics_plant(scs[0])

    def floor_two() -> None:  # the same steps split over two threads: what the machine gives
        def half(p: MujocoPlant) -> None:
            p.reset(STRAIGHT, 1.0)
            straight_steps(p.model._address, p.data._address, steps // 2)

        with mjbind.timers_paused():
            pair = [threading.Thread(target=half, args=(p,)) for p in (plant, plant2)]
            for t in pair:
                t.start()
            for t in pair:
                t.join()

    def sweep(workers: int, backend: str) -> Callable[[], None]:
        def go() -> None:
            out = run_batch(scs, "physics", workers, backend=backend)  # type: ignore[arg-type]
            assert all(identical(a, r.runs["physics"]) for a, r in zip(serial, out, strict=True))
        return go

    fns = {"floor": floor, "floor, timers on": floor_timers, "floor, 2 threads": floor_two,
           "threads 1": sweep(1, "threads"), "threads 2": sweep(2, "threads"),
           "processes 2": sweep(2, "processes")}
    best: dict[str, tuple[float, float]] = {}  # (wall, process CPU) of the best round
    for fn in fns.values():
        fn()
    for _ in range(max(1, repeat)):
        for k, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            w, c = time.perf_counter() - w0, time.process_time() - c0
            if k not in best or w < best[k][0]:
                best[k] = (w, c)
    print(f"\n## sweep ({runs} runs of lane_change {horizon:g} s at 100 Hz, plant='physics',"
          f" best of {repeat}, wall clock; {load()})\n")
    print("floor: straight-ahead mj_step on one core, MuJoCo's timers off as in the compiled"
          " loop; 'floor, timers on': the bindings' default; 'floor, 2 threads': the same"
          " steps split over two threads stepping from compiled code (the machine's own"
          " two-core scaling, the ceiling of any 2-thread sweep).\n")
    print("| backend | physics steps/s (wall) | vs floor (1 core) | vs floor, timers on |"
          " vs threads 1 | cores used (CPU s / wall s) | steps per CPU-second |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    one = steps / best["threads 1"][0]
    f = steps / best["floor"][0]
    f_on = steps / best["floor, timers on"][0]
    for k in fns:
        w, c = best[k]
        r = steps / w
        used, per = ((f"{c / w:.2f}", f"{steps / c:,.0f}") if k != "processes 2"
                     else ("(workers)", "(workers)"))
        print(f"| {k} | {r:,.0f} | {r / f:.2f} | {r / f_on:.2f} | {r / one:.2f} | {used} |"
              f" {per} |")
    f2 = steps / best["floor, 2 threads"][0]
    r2 = steps / best["threads 2"][0]
    print(f"\nThe machine's two-thread scaling of straight-ahead steps in this run: {f2 / f:.2f}"
          f" (2.00 = two whole cores); the 2-thread sweep reaches {r2 / f2:.2f} of that"
          f" two-thread floor, and one thread {one / f:.2f} of the one-core floor.")
    print(f"Every sweep's logs bit-identical to serial runs; {available()} cores available.")


# --------------------------------------------------------------------------- speed sweep


def _cpu_of(fn: Callable[[], object]) -> float:
    """CPU seconds of ``fn()`` in this process, all its threads (run_scenario's plants); a
    run that fails (the sweep's fast points leave the road) counts as far as it ran."""
    from carsim.errors import CarsimError

    t0 = time.process_time()
    with contextlib.suppress(CarsimError):
        fn()
    return time.process_time() - t0


def _dry_run_estimate(loop_env: str) -> str:
    """The estimate line of ``carsim sweep speed --dry-run`` under ``CARSIM_LOOP``."""
    env = dict(os.environ, CARSIM_LOOP=loop_env)
    with tempfile.TemporaryDirectory() as tmp:
        code = "import sys; from carsim.cli import main; sys.exit(main(sys.argv[1:]))"
        p = subprocess.run([sys.executable, "-c", code, "sweep", "speed", "--dry-run",
                            "--out", str(Path(tmp) / "speed")], capture_output=True,
                           text=True, env=env, check=True)
    return next(line for line in p.stdout.splitlines() if "estimated CPU time" in line)


def bench_speed(scale: float, repeat: int) -> None:
    from carsim.experiment import run_scenario
    from carsim.fast import dispatch
    from carsim.sweep.builtin import builtin_sweeps
    from carsim.sweep.command import estimate_cpu
    from carsim.sweep.resolve import resolve_point
    from carsim.sweep.spec import load_sweep

    spec = load_sweep(builtin_sweeps()["speed"])
    sc = resolve_point(spec, 0, {"speed_scale": scale})
    print(f"\n## a speed sweep point: {spec.name}, speed_scale {scale:g} ({sc.horizon:g} s,"
          f" {sc.control_period * 1000:g} ms control, {sc.physics.timestep * 1000:g} ms"
          f" physics; reference {type(sc.reference).__name__}; best of {repeat}, CPU clock;"
          f" {load()})\n")
    args = run_args(sc)
    phys, kin = make_physics_plant(sc), KinematicPlant(sc.params)
    fns: dict[str, Callable[[], object]] = {
        "physics, python": lambda: run_sampled(sc.controller(), phys, *args),
        "physics, compiled": lambda: loop.run_sampled_fast(sc.controller(), phys, *args),
        "kinematic sampled, python": lambda: run_sampled(sc.controller(), kin, *args),
        "kinematic sampled, compiled": lambda: run_kinematic_fast(sc.controller(), kin, *args),
    }
    same = {"physics": identical(fns["physics, python"](), fns["physics, compiled"]()),
            "kinematic sampled": identical(fns["kinematic sampled, python"](),
                                           fns["kinematic sampled, compiled"]())}

    def point(loop_env: str) -> Callable[[], object]:
        def run() -> object:
            os.environ[dispatch.LOOP_ENV] = loop_env
            try:
                return run_scenario(sc, spec.plant)
            finally:
                os.environ.pop(dispatch.LOOP_ENV, None)
        return run

    fns["point (run_scenario, both), python"] = point("python")
    fns["point (run_scenario, both), compiled"] = point("auto")
    best = interleaved(fns, repeat)
    print("| run | python [s] | compiled [s] | speed-up | worst median/best | logs |")
    print("|---|---:|---:|---:|---:|---|")
    for what in ("physics", "kinematic sampled", "point (run_scenario, both)"):
        (bp, mp), (bc, mc) = best[f"{what}, python"], best[f"{what}, compiled"]
        print(f"| {what} | {bp:.4f} | {bc:.4f} | {bp / bc:.1f}x |"
              f" {max(mp / bp, mc / bc):.2f} |"
              f" {'-' if what not in same else 'bit-identical' if same[what] else 'DIFFER'} |")
    res = point("auto")()
    print(f"\nThe point's runs as run_scenario times them (wall, compiled loops):"
          f" {', '.join(f'{k} {v:.3f} s' for k, v in res.wall_time.items())}"  # type: ignore[attr-defined]
          f" ({res.loops}).")  # type: ignore[attr-defined]

    points = spec.points()
    print(f"\n## the whole {spec.name} sweep: --dry-run estimate vs the CPU time of its"
          f" {len(points)} runs (run_scenario, both plants, no metrics; {load()})\n")
    print("| loops | dry-run estimate [CPU s] | estimate in-process [CPU s] | actual [CPU s] |"
          " actual/estimate |")
    print("|---|---:|---:|---:|---:|")
    actual: dict[str, float] = {}
    for loop_env in ("python", "auto"):
        line = _dry_run_estimate(loop_env)
        cli = float(line.split("estimated CPU time ")[1].split()[0])
        os.environ[dispatch.LOOP_ENV] = loop_env
        try:
            est = estimate_cpu(spec, points)
            actual[loop_env] = sum(_cpu_of(lambda p=p: run_scenario(p.scenario, spec.plant))
                                   for p in points)
        finally:
            os.environ.pop(dispatch.LOOP_ENV, None)
        name = "python" if loop_env == "python" else "compiled"
        print(f"| {name} | {cli:.0f} | {est:.1f} | {actual[loop_env]:.1f} |"
              f" {actual[loop_env] / est:.2f} |")
    print(f"\nThe sweep's runs: {actual['python'] / actual['auto']:.2f}x faster on the"
          " compiled loops (the kinematic-continuous run, scipy, is the same in both).")


def available() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def _digest(array: np.ndarray | None) -> str:
    """As benchmarks/identical_logs.py fingerprints an array."""
    if array is None:
        return "none"
    a = np.ascontiguousarray(np.asarray(array, dtype=float))
    return f"{a.shape}:" + hashlib.sha256(a.tobytes()).hexdigest()[:16]


@numba.njit(nogil=True)
def tyre_calls(tc: object, ps: np.ndarray, sd: np.ndarray, qvel: np.ndarray,
               xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray, xfrc: np.ndarray,
               cvel: np.ndarray, scom: np.ndarray, n: int) -> None:
    """``n`` compiled tyre steps (4 wheels each) on the data's current state."""
    rec = ps[0]
    for _ in range(n):
        tyre_step(tc, rec, sd, qvel, xaxis, xpos, xipos, xfrc, cvel, scom)


@jit_loop
def tyre_calls_along(tc: object, ps: np.ndarray, slips: np.ndarray, sd: np.ndarray,
                     qvel: np.ndarray, xaxis: np.ndarray, xpos: np.ndarray, xipos: np.ndarray,
                     xfrc: np.ndarray, cvel: np.ndarray, scom: np.ndarray, rounds: int) -> None:
    """``rounds`` passes of compiled tyre steps over snapshots (leading axis) of their inputs,
    each step reading its snapshot in place (views: no copy, no reference counts)."""
    rec = ps[0]
    slip = rec.tslip
    for _ in range(rounds):
        for s in range(slips.shape[0]):
            for i in range(4):
                slip[i, 0], slip[i, 1] = slips[s, i, 0], slips[s, i, 1]
            tyre_step(tc, rec, sd[s], qvel[s], xaxis[s], xpos[s], xipos[s], xfrc, cvel[s],
                      scom[s])


_TYRE_INPUTS = ("sensordata", "qvel", "xaxis", "xpos", "xipos", "cvel", "subtree_com")


def tyre_snapshots(sc: Scenario) -> tuple[Trajectory, dict[str, np.ndarray]]:
    """The Python loop's run of ``sc`` and the tyre step's inputs every
    :data:`TYRE_SNAPSHOT_EVERY` physics steps (``tslip`` and the data's arrays, stacked)."""
    plant = make_physics_plant(sc)
    tyres = plant.tyres
    assert tyres is not None
    apply, count = tyres.apply, [0]
    snaps: dict[str, list[np.ndarray]] = {k: [] for k in ("tslip", *_TYRE_INPUTS)}

    def recording() -> None:
        if count[0] % TYRE_SNAPSHOT_EVERY == 0:
            snaps["tslip"].append(tyres.state)
            for k in _TYRE_INPUTS:
                snaps[k].append(np.array(getattr(plant.data, k)))
        count[0] += 1
        apply()

    tyres.apply = recording  # type: ignore[method-assign]
    tr = run_sampled(sc.controller(), plant, *run_args(sc))
    return tr, {k: np.ascontiguousarray(np.stack(v)) for k, v in snaps.items()}


def bench_tyres(horizon: float, repeat: int, calls: int) -> None:
    print(f"\n## magic-formula tyres in the compiled loop ({horizon:g} s runs at 100 Hz, best of"
          f" {repeat}, CPU clock; {load()})\n")
    print("| scenario | contact [ns/step] | magic formula [ns/step] | tyre step, final state"
          " [ns] | tyre step, run's states [ns] | share of MF step, final state | share, run's"
          " states | MF logs python = compiled |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for name in ("lane_change", "parking", "shuttle"):
        base = get_scenario(name).with_(horizon=horizon, control_period=0.01)
        mf = base.with_(physics=dataclasses.replace(base.physics, tyre="magic_formula"))
        plants = {"contact": make_physics_plant(base), "mf": make_physics_plant(mf)}
        scs = {"contact": base, "mf": mf}
        runs: dict[str, Trajectory] = {}

        def run(k: str, scs: dict[str, Scenario] = scs,
                plants: dict[str, MujocoPlant] = plants,
                runs: dict[str, Trajectory] = runs) -> None:
            sc = scs[k]
            runs[k] = loop.run_sampled_fast(sc.controller(), plants[k], *run_args(sc))

        t = interleaved({k: (lambda k=k: run(k)) for k in scs}, repeat)
        steps = round(horizon / plants["mf"].timestep)
        py, snaps = tyre_snapshots(mf)
        same = identical(py, runs["mf"])
        plant = plants["mf"]
        arr = loop.plant_arrays(plant)
        b = arr.binding
        ps, _, _ = loop.plant_state(plant, arr, 2)
        args = (arr.tc, ps, b.sensordata, b.qvel, b.xaxis, b.xpos, b.xipos, b.xfrc_applied,
                b.cvel, b.subtree_com)
        along = (arr.tc, ps, snaps["tslip"], *(snaps[k] for k in _TYRE_INPUTS[:5]),
                 b.xfrc_applied, snaps["cvel"], snaps["subtree_com"])
        n_snap = len(snaps["tslip"])
        rounds = max(1, calls // n_snap)
        tt = interleaved({"final": lambda args=args: tyre_calls(*args, calls),
                          "along": lambda along=along, n=rounds: tyre_calls_along(*along, n)},
                         repeat)
        ns = {k: 1e9 * v[0] / steps for k, v in t.items()}
        final_ns = 1e9 * tt["final"][0] / calls
        along_ns = 1e9 * tt["along"][0] / (rounds * n_snap)
        print(f"| {name} | {ns['contact']:.0f} | {ns['mf']:.0f} | {final_ns:.0f} |"
              f" {along_ns:.0f} | {final_ns / ns['mf']:.1%} | {along_ns / ns['mf']:.1%} |"
              f" {'yes' if same else 'NO'} |")


def check_baseline(path: Path) -> int:
    """Fingerprint the compiled loop's physics runs against identical_logs.py's saved file."""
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
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument("--horizon", type=float, default=20.0, help="run length [s]")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--rates", default="100,1000", help="control rates [Hz], comma-separated")
    p.add_argument("--runs", type=int, default=64, help="runs in the sweep")
    p.add_argument("--sweep-horizon", type=float, default=5.0, help="sweep run length [s]")
    p.add_argument("--speed-scale", type=float, default=10.0,
                   help="speed_scale of the speed sweep point (section speed)")
    p.add_argument("--tyre-calls", type=int, default=200_000,
                   help="compiled tyre steps timed (section tyres)")
    p.add_argument("--compile-repeat", type=int, default=3,
                   help="empty caches of the compile section")
    p.add_argument("--only", default=",".join(SECTIONS))
    p.add_argument("--check-baseline", type=Path, metavar="JSON",
                   help="only compare the compiled physics runs of every built-in scenario"
                        " with fingerprints saved by identical_logs.py --save")
    args = p.parse_args(argv)
    if args.check_baseline:
        return check_baseline(args.check_baseline)
    only = args.only.split(",")
    print(f"# carsim.fast benchmark: MuJoCo {mujoco.__version__}, numba {numba.__version__},"
          f" {os.cpu_count()} cores; {load()} (1, 5, 15 min: {os.getloadavg()})")
    if "loop" in only:
        bench_loop(args.scenarios.split(","), args.horizon, args.repeat,
                   tuple(float(r) for r in args.rates.split(",")))
    if "compile" in only:
        bench_compile(args.compile_repeat)
    if "sweep" in only:
        bench_sweep(args.sweep_horizon, args.runs, args.repeat)
    if "speed" in only:
        bench_speed(args.speed_scale, args.repeat)
    if "tyres" in only:
        bench_tyres(args.horizon, args.repeat, args.tyre_calls)
    return 0


if __name__ == "__main__":
    sys.exit(main())
