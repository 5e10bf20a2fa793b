"""A whole ``carsim sweep`` of physics runs on 1 and 2 cores, beside MuJoCo's batched stepping.

The sweep (written next to its stores as ``cores.toml``): ``--runs`` lane changes of
``--horizon`` seconds on the MuJoCo car alone (``plant = "physics"``), with measurement
noise, one noise seed per point (``physics.seed``): one car, so one MuJoCo model per worker.

* ``carsim sweep``: the real command, ``python -m carsim.sweep cores.toml --out FOLDER
  --backend B --workers W --no-pictures`` into a fresh folder, wall clock of the whole
  process (start-up, imports, numba's cache, pool start, the runs, the store), for
  ``--backend threads`` and ``processes`` at ``--workers 1`` and ``2``; the rounds are
  interleaved (t1, t2, p1, p2, t1, ...), best and median quoted, and the speed-up is
  workers 1 over workers 2 of the medians; ``start-up alone``: the same command on a sweep
  of 2 runs of 0.1 s (what the whole command pays besides its runs), in the same rounds;
* ``in process``: the same runs in this process, warm (model built, loop compiled): one
  after the other through the compiled loop, and on 2 threads
  (:func:`carsim.batch.iter_batch` with ``backend="threads"``): the runs without start-up;
* ``rollout``: ``mujoco.rollout.rollout`` with ``nthread`` 1 and 2 replaying the very runs'
  actuator controls (every physics step, rebuilt from each compiled run's logged commands
  as benchmarks/fast_loop.py does: :func:`fast_loop.replay_input`), same model and initial
  states, MuJoCo's timers off as in the compiled loop, in chunks of ``--chunk`` runs (the
  state output of all runs at once would not fit); each replay's final ``qpos`` is
  checked against its run's. The open-loop physics of the same trajectories: the floor of
  any closed loop on this machine.
* ``mjbatch``: printed as not measured when ``import mjbatch`` fails (mjbatch 0.1.4 pins
  ``mujoco==3.14.0`` and its extension links ``libmujoco.so.3.14.0``, so it cannot run
  beside the MuJoCo carsim uses).

The machine's load average is printed with the table: the cores may be shared.

    PYTHONPATH=$PWD python benchmarks/sweep_cores.py [--runs 64] [--horizon 40]
        [--rounds 3] [--chunk 8]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fast_loop import replay_input, run_args  # noqa: E402

from carsim.batch import iter_batch  # noqa: E402
from carsim.experiment import make_physics_plant, run_scenario  # noqa: E402
from carsim.fast import loop, mjbind  # noqa: E402
from carsim.scenario import Scenario  # noqa: E402
from carsim.sweep.command import prepare  # noqa: E402
from carsim.sweep.spec import load_sweep  # noqa: E402
from carsim.threads import cached_physics_plant  # noqa: E402

#: Measurement noise of the runs (x, y, theta, psi) [m, m, rad, rad].
NOISE_STD = (0.002, 0.002, 0.001, 0.001)


def sweep_text(runs: int, horizon: float) -> str:
    seeds = ", ".join(str(s) for s in range(runs))
    noise = ", ".join(f"{v:g}" for v in NOISE_STD)
    return (f'name = "cores"\nbase = "lane_change"\nplant = "physics"\n'
            f'[set]\nhorizon = {horizon:g}\n"physics.noise_std" = [{noise}]\n'
            f'[axes]\n"physics.seed" = [{seeds}]\n')


def command(sweep: Path, out: Path, backend: str, workers: int) -> float:
    """Wall seconds of one whole ``carsim sweep`` into the fresh folder ``out``."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "carsim.sweep", str(sweep), "--out", str(out),
                           "--backend", backend, "--workers", str(workers), "--no-pictures"],
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0 or "0 failed" not in proc.stdout:
        raise SystemExit(f"carsim sweep --backend {backend} --workers {workers}:"
                         f" {proc.stdout}{proc.stderr}")
    return seconds


def best_median(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def replays(scs: list[Scenario]) -> tuple[mujoco.MjModel, np.ndarray, np.ndarray, np.ndarray,
                                          list[np.ndarray]]:
    """``(model, ctrl (runs, steps, nu), state0 (runs, nstate), warmstart (runs, nv), final
    qpos of each run)`` of the compiled runs of ``scs`` (one car: one model)."""
    plant = make_physics_plant(scs[0])
    ctrls, states, warms, ends = [], [], [], []
    for sc in scs:
        plant.config = dataclasses.replace(plant.config, seed=sc.physics.seed)
        traj = loop.run_sampled_fast(sc.controller(), plant, *run_args(sc))
        ends.append(plant.data.qpos.copy())
        ctrl, s0, warm = replay_input(sc, plant, traj)
        ctrls.append(ctrl)
        states.append(s0)
        warms.append(warm)
    return plant.model, np.stack(ctrls), np.stack(states), np.stack(warms), ends


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=64, help="points of the sweep")
    p.add_argument("--horizon", type=float, default=40.0, help="length of each run [s]")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the commands")
    p.add_argument("--chunk", type=int, default=8, help="runs per rollout call")
    args = p.parse_args()
    variants = [(b, w) for b in ("threads", "processes") for w in (1, 2)]
    wall: dict[tuple[str, int], list[float]] = {v: [] for v in variants}
    start: dict[tuple[str, int], list[float]] = {v: [] for v in variants}
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "cores.toml"
        sweep.write_text(sweep_text(args.runs, args.horizon))
        tiny = Path(tmp) / "start.toml"  # the start-up alone: 2 runs of 10 control periods
        tiny.write_text(sweep_text(2, 0.1))
        for r in range(args.rounds):
            for backend, workers in variants:
                out = Path(tmp) / f"{backend}{workers}_{r}"
                wall[(backend, workers)].append(command(sweep, out, backend, workers))
                out = Path(tmp) / f"start_{backend}{workers}_{r}"
                start[(backend, workers)].append(command(tiny, out, backend, workers))
        load_commands = os.getloadavg()[0]
        scs = [pt.scenario for pt in prepare(load_sweep(sweep))[0]]

    def serial() -> None:
        for sc in scs:
            run_scenario(sc, "physics", physics_factory=cached_physics_plant)

    def threads() -> None:
        for _ in iter_batch(scs, "physics", workers=2, backend="threads"):
            pass

    serial()  # warm: the model built, the loop loaded
    in_process = {"serial": best_median(serial, args.rounds),
                  "2 threads": best_median(threads, args.rounds)}
    model, ctrl, state0, warm, ends = replays(scs)
    nstep = ctrl.shape[1]
    datas = [mujoco.MjData(model) for _ in range(2)]
    out = np.empty((args.chunk, nstep, state0.shape[1]))
    same_end = True

    def replay(nthread: int) -> None:
        nonlocal same_end
        with mjbind.timers_paused():
            for start in range(0, len(scs), args.chunk):
                part = slice(start, min(start + args.chunk, len(scs)))
                n = part.stop - part.start
                rollout.rollout(model, datas[:nthread], state0[part], ctrl[part],
                                initial_warmstart=warm[part], state=out[:n])
                for k in range(n):  # FULLPHYSICS: time, then qpos
                    same_end &= bool(np.array_equal(out[k, -1, 1:1 + model.nq],
                                                    ends[start + k]))

    rolled = {n: best_median(lambda n=n: replay(n), args.rounds) for n in (1, 2)}
    try:
        import mjbatch  # noqa: F401
        mjbatch_note = "importable, not measured here"
    except Exception as exc:  # noqa: BLE001 - any failure to load it is the finding
        mjbatch_note = f"not measured: import mjbatch fails ({type(exc).__name__}: {exc})"

    steps = args.runs * round(args.horizon / scs[0].physics.timestep)
    print(f"{args.runs} x lane_change {args.horizon:g} s, plant physics, noise seeds;"
          f" {steps} physics steps in all; {args.rounds} rounds; load {load_commands:.1f}"
          f" during the commands, {os.getloadavg()[0]:.1f} now; {os.cpu_count()} CPUs\n")
    print("| what | 1 core best [s] | 1 core median [s] | 2 cores best [s] |"
          " 2 cores median [s] | **1 core / 2 cores** (medians) |")
    print("|---|---:|---:|---:|---:|---:|")
    for backend in ("threads", "processes"):
        one, two = wall[(backend, 1)], wall[(backend, 2)]
        print(f"| carsim sweep --backend {backend} | {min(one):.2f} |"
              f" {statistics.median(one):.2f} | {min(two):.2f} | {statistics.median(two):.2f}"
              f" | **{statistics.median(one) / statistics.median(two):.2f}x** |")
        one, two = start[(backend, 1)], start[(backend, 2)]
        print(f"| start-up alone (2 runs of 0.1 s), {backend} | {min(one):.2f} |"
              f" {statistics.median(one):.2f} | {min(two):.2f} | {statistics.median(two):.2f}"
              " | |")
    (sb, sm), (tb, tm) = in_process["serial"], in_process["2 threads"]
    print(f"| in process, warm (serial / 2 threads) | {sb:.2f} | {sm:.2f} | {tb:.2f} | {tm:.2f}"
          f" | {sm / tm:.2f}x |")
    (rb1, rm1), (rb2, rm2) = rolled[1], rolled[2]
    print(f"| mujoco.rollout replay (nthread 1 / 2) | {rb1:.2f} | {rm1:.2f} | {rb2:.2f} |"
          f" {rm2:.2f} | {rm1 / rm2:.2f}x |")
    print(f"\nreplay end states {'= the runs' if same_end else 'DIFFER from the runs'};"
          f" mjbatch: {mjbatch_note}")
    best_cmd = min(statistics.median(wall[(b, 2)]) for b in ("threads", "processes"))
    print(f"closed-loop sweep on 2 cores (best backend, whole command) / rollout nthread=2"
          f" (open loop, physics only): {best_cmd / rm2:.2f}x the time;"
          f" warm 2 threads / rollout nthread=2: {tm / rm2:.2f}x")


if __name__ == "__main__":
    main()
