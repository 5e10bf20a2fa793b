"""Performance benchmark of carsim: one run, one table, ratios from the same run.

Measured (every figure is the **best of ``--repeat``** timings unless the row says
otherwise; the ``median`` is given in the note so the noise of a shared machine shows):

* ``floor``      raw MuJoCo stepping of the car (``models/scene.xml`` through MujocoPlant,
  reset to drive straight at 1 m/s with constant ctrl): ``mj_step(m, d, nstep=N)`` in C,
  and one Python call per step -- the floor nothing can beat;
* ``loop``       the closed loop (controller + MujocoPlant via ``run_sampled``) at 100 Hz and
  at every physics step (1 kHz): physics steps/s and the ratio to the floor;
* ``kinematic``  the ideal kinematic runs (continuous, sampled) of each scenario vs its
  physics run: wall-time ratio;
* ``rollout``    ``mujoco.rollout`` (open loop, 1 and 2 threads; and one call per control
  period, the only way it could serve a closed loop);
* ``batch``      ``carsim.batch.run_batch`` on all cores vs the same runs one by one
  (cold: first pool of the process, fork server start included; warm: later calls);
* ``validate``   wall time of ``python -m carsim.cli validate`` (subprocess, once), and
  the same workload through ``run_batch``;
* ``render``     ``carsim.render.render_video`` frames/s (render, and render + encode).

Usage::

    python benchmarks/bench.py               # full run (a few minutes)
    python benchmarks/bench.py --quick       # shorter runs, fewer repeats (~1 min)
    python benchmarks/bench.py --only floor,loop --repeat 7
    python benchmarks/bench.py --out /tmp/bench.md   # also write the tables as Markdown
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np

# Off-screen rendering: mujoco reads MUJOCO_GL once, at its first import.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

import carsim  # noqa: E402
from carsim.batch import BatchPool, available_cores, run_batch  # noqa: E402
from carsim.experiment import RunResult, make_physics_plant, run_scenario  # noqa: E402
from carsim.kinematic_plant import KinematicPlant  # noqa: E402
from carsim.kinematics import CarState  # noqa: E402
from carsim.physics import MujocoPlant, PhysicsConfig  # noqa: E402
from carsim.plant import Measurement  # noqa: E402
from carsim.scenario import SCENARIOS, Scenario, get_scenario  # noqa: E402
from carsim.simulate import run_continuous, run_sampled  # noqa: E402
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep  # noqa: E402

#: Folder holding the carsim package this process imported: the ``validate`` subprocess
#: runs the same code.
CARSIM_ROOT = Path(carsim.__file__).resolve().parent.parent

T = TypeVar("T")
SECTIONS = ("floor", "loop", "rollout", "batch", "kinematic", "validate", "render")


@dataclass
class Row:
    """One line of the result table."""

    section: str
    name: str
    value: float | None
    unit: str
    ratio: float | None = None
    target: str = ""
    ok: bool | None = None
    note: str = ""


@dataclass(frozen=True)
class Timing:
    """Best and median of repeated wall-clock measurements [s], and the last result."""

    best: float
    median: float
    result: object


#: Clock of the single-process measurements: "cpu" (this process's CPU time: robust to
#: other load on a shared machine) or "wall". Parallel measurements always use wall time.
CLOCK = "cpu"


def timed(fn: Callable[[], T], repeat: int, clock: str | None = None) -> Timing:
    """Run ``fn`` ``repeat`` times; best and median time on ``clock`` (default CLOCK)."""
    now = time.process_time if (clock or CLOCK) == "cpu" else time.perf_counter
    times = []
    result: object = None
    for _ in range(max(1, repeat)):
        t0 = now()
        result = fn()
        times.append(now() - t0)
    return Timing(min(times), statistics.median(times), result)


def interleaved(fns: dict[str, Callable[[], object]], repeat: int,
                clock: str | None = None) -> dict[str, Timing]:
    """Time several functions round-robin (a, b, a, b, ...), so that a spell of load on the
    machine hits all of them alike; best and median of each."""
    now = time.process_time if (clock or CLOCK) == "cpu" else time.perf_counter
    times: dict[str, list[float]] = {k: [] for k in fns}
    last: dict[str, object] = {}
    for _ in range(max(1, repeat)):
        for k, fn in fns.items():
            t0 = now()
            last[k] = fn()
            times[k].append(now() - t0)
    return {k: Timing(min(v), statistics.median(v), last[k]) for k, v in times.items()}


def at_least(x: float) -> tuple[str, Callable[[float], bool]]:
    return f">= {x:g}x", lambda r: r >= x


def at_most(x: float) -> tuple[str, Callable[[float], bool]]:
    return f"<= {x:g}x", lambda r: r <= x


def row(section: str, name: str, value: float | None, unit: str, ratio: float | None = None,
        target: tuple[str, Callable[[float], bool]] | None = None, note: str = "") -> Row:
    ok = None
    if target is not None and ratio is not None and math.isfinite(ratio):
        ok = target[1](ratio)
    return Row(section, name, value, unit, ratio, target[0] if target else "", ok, note)


def spread(t: Timing) -> str:
    return f"median {t.median / t.best:.2f}x best"


def load() -> str:
    """The 1-minute load average now (other processes compete for the cores)."""
    return f"load {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "load ?"


# --------------------------------------------------------------------------- floor


def driving_plant() -> tuple[MujocoPlant, np.ndarray]:
    """The default MujocoPlant and its full physics state driving straight at 1 m/s."""
    plant = MujocoPlant(PhysicsConfig())
    plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 1.0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(plant.model, spec))
    mujoco.mj_getState(plant.model, plant.data, state, spec)
    return plant, state


def bench_floor(n: int, repeat: int) -> tuple[list[Row], float]:
    plant, _ = driving_plant()
    m, d = plant.model, plant.data
    start = CarState(0.0, 0.0, 0.0, 0.0)

    def c_loop() -> None:
        plant.reset(start, 1.0)
        mujoco.mj_step(m, d, nstep=n)

    def py_loop() -> None:
        plant.reset(start, 1.0)
        step = mujoco.mj_step
        for _ in range(n):
            step(m, d)

    def split_loop() -> None:
        plant.reset(start, 1.0)
        s1, s2 = mujoco.mj_step1, mujoco.mj_step2
        for _ in range(n):
            s2(m, d)
            s1(m, d)

    tt = interleaved({"c": c_loop, "py": py_loop, "split": split_loop}, 3 * repeat)
    tc, tp, ts = tt["c"], tt["py"], tt["split"]  # cheap: 3x the repeats for the floor
    floor = n / tc.best
    if d.ncon != 4 or not np.all(np.isfinite(d.qpos)):
        print(f"warning: after the floor run ncon = {d.ncon} (expected 4 tyres on the floor)",
              file=sys.stderr)
    rows = [
        row("floor", "mj_step, C loop (nstep)", floor, "steps/s", 1.0,
            note=f"{n} steps, {1e6 / floor:.2f} us/step; {spread(tc)}; = the floor"),
        row("floor", "mj_step, one Python call per step", n / tp.best, "steps/s",
            tc.best / tp.best, note=spread(tp)),
        row("floor", "mj_step2 + mj_step1 per step (plant's split)", n / ts.best, "steps/s",
            tc.best / ts.best, note=spread(ts)),
    ]
    return rows, floor


# --------------------------------------------------------------------------- closed loop


def loop_scenario(horizon: float, period: float) -> Scenario:
    return get_scenario("lane_change").with_(horizon=horizon, control_period=period)


def record_ctrl(sc: Scenario, plant: MujocoPlant) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop run recording ``d.ctrl`` at every physics step; returns (ctrl, qpos end).

    ``mujoco.mj_step2`` is wrapped for the length of the run (the plant looks it up at
    every control period), so nothing of the plant changes.
    """
    rows: list[np.ndarray] = []
    step2 = mujoco.mj_step2

    def recording(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        rows.append(d.ctrl.copy())
        step2(m, d)

    mujoco.mj_step2 = recording
    try:
        run_sampled(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                    sc.control_period, "physics")
    finally:
        mujoco.mj_step2 = step2
    return np.array(rows), plant.data.qpos.copy()


def controller_cost(horizon: float, repeat: int, calls: int = 2000) -> float:
    """CPU seconds of one ``controller.update`` call (lane_change, 100 Hz)."""
    sc = loop_scenario(horizon, 0.01)
    ctl = sc.controller()
    ini = sc.initial

    def updates() -> None:
        ctl.reset(Measurement(0.0, ini.x, ini.y, ini.theta, ini.psi), sc.u1, sc.p1)
        for k in range(calls):
            ctl.update(Measurement(0.01 * k, ini.x + 0.01 * k, ini.y, ini.theta, ini.psi),
                       0.01)

    return timed(updates, repeat).best / calls


def bench_loop(horizon: float, repeat: int, floor: float) -> list[Row]:
    rows = []
    per_call = controller_cost(horizon, repeat)
    for period, label, target in ((0.01, "100 Hz", at_least(0.9)),
                                  (0.001, "1 kHz", at_least(0.75))):
        sc = loop_scenario(horizon, period)
        plant = make_physics_plant(sc)
        steps = round(sc.horizon / sc.physics.timestep)
        periods = round(sc.horizon / period)

        def run(sc: Scenario = sc, plant: MujocoPlant = plant) -> None:
            run_sampled(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                        sc.control_period, "physics")

        # The same trajectory without controller, profile evaluation or logging: its ctrl
        # replayed through the plant's step sequence (reproduces the run bit for bit).
        ctrl_rows, q_end = record_ctrl(sc, plant)

        def replay(sc: Scenario = sc, plant: MujocoPlant = plant,
                   ctrl_rows: np.ndarray = ctrl_rows) -> None:
            plant.reset(sc.initial, sc.u1)
            m, d = plant.model, plant.data
            ctrl = d.ctrl
            s1, s2 = mujoco.mj_step1, mujoco.mj_step2
            for r in ctrl_rows:
                ctrl[:] = r
                s2(m, d)
                s1(m, d)

        tt = interleaved({"replay": replay, "loop": run}, repeat)
        plant.reset(sc.initial, sc.u1)
        replay()
        same = bool(np.array_equal(plant.data.qpos, q_end))
        t, tr = tt["loop"], tt["replay"]
        rate = steps / t.best
        replay_rate = steps / tr.best
        per_period = (t.best - tr.best) / periods
        rows.append(row("loop", f"  replay of the {label} run's ctrl (same trajectory)",
                        replay_rate, "steps/s", replay_rate / floor,
                        note=f"no controller/logging; {'bit-identical' if same else 'DIFFERS'}"
                             f" end state; solver iterates when steering; {spread(tr)}"))
        rows.append(row("loop", f"closed loop {label} (run_sampled, physics)", rate,
                        "steps/s", rate / floor, target,
                        f"lane_change {horizon:g} s; vs the straight-ahead floor; {spread(t)}"))
        rows.append(row("loop", f"  closed loop {label} vs its replay", None, "",
                        rate / replay_rate, target,
                        f"Python around the steps: {1e6 * per_period:.1f} us per control"
                        f" period"))
        n_steps = round(period / sc.physics.timestep)
        rows.append(row("loop", f"  ceiling at {label} with only controller.update in Python",
                        None, "", 1.0 / (1.0 + per_call * floor / n_steps),
                        note=f"controller.update {1e6 * per_call:.1f} us per call vs"
                             f" {n_steps} x {1e6 / floor:.2f} us of mj_step"))
        if period == 0.001:
            rows += loop_breakdown(run, plant, per_period, per_call, periods, repeat)
    tb = timed(lambda: make_physics_plant(loop_scenario(horizon, 0.01)), repeat)
    rows.append(row("loop", "MujocoPlant build + settle", tb.best, "s",
                    note=f"once per run; = {tb.best * floor:,.0f} steps; {spread(tb)}"))
    return rows


def loop_breakdown(run: Callable[[], None], plant: MujocoPlant, per_period: float,
                   per_call: float, periods: int, repeat: int) -> list[Row]:
    """The Python per control period, by piece: each logging call is measured by the time
    the run saves without it (an instance attribute stands in for the method; it is only
    logged, so the trajectory is the same)."""
    state = plant.true_state()
    saved = {}
    for name, stand_in in (("diagnostics", lambda: {}), ("true_state", lambda: state),
                           ("qpos", None)):

        def without(name: str = name, stand_in: object = stand_in) -> None:
            setattr(plant, name, stand_in)
            try:
                run()
            finally:
                delattr(plant, name)

        tt = interleaved({"with": run, "without": without}, repeat)
        saved[name] = (tt["with"].best - tt["without"].best) / periods
    rest = per_period - per_call - sum(saved.values())
    out = [row("loop", "    1 kHz, per period: controller.update()", 1e6 * per_call,
               "us", note="measured alone")]
    out += [row("loop", f"    1 kHz, per period: plant.{name}() for the log", 1e6 * v, "us",
                note="run time saved without it") for name, v in saved.items()]
    out.append(row("loop", "    1 kHz, per period: the rest", 1e6 * rest, "us",
                   note="advance() around mj_step (ctrl, checks, Measurement) and the"
                        " run_sampled loop"))
    return out


# --------------------------------------------------------------------------- rollout


def bench_rollout(n: int, nbatch: int, repeat: int, floor: float) -> list[Row]:
    from mujoco import rollout

    plant, state = driving_plant()
    m = plant.model
    ctrl = plant.data.ctrl.copy()
    datas = [mujoco.MjData(m) for _ in range(2)]
    rows = []
    init = np.tile(state, (nbatch, 1))
    control = np.tile(ctrl, (nbatch, n, 1))
    for nthread in (1, 2):
        with rollout.Rollout(nthread=nthread if nthread > 1 else 0) as r:
            t = timed(lambda r=r, k=nthread: r.rollout(m, datas[:k], init, control, nstep=n),
                      repeat, "wall")
        rate = nbatch * n / t.best
        rows.append(row("rollout", f"rollout open loop, {nbatch} cars, {nthread} thread(s)",
                        rate, "steps/s", rate / floor,
                        note=f"{nbatch} x {n} steps; wall time; {spread(t)}"))
    # One call per 10-step control period, as a closed loop would need it.
    per, calls = 10, max(1, n // 10)
    st_out = np.empty((1, per, len(state)))
    sd_out = np.empty((1, per, m.nsensordata))
    c1 = np.tile(ctrl, (1, per, 1))
    with rollout.Rollout(nthread=0) as r:
        def periods() -> None:
            s = state[None, :].copy()
            for _ in range(calls):
                r.rollout([m], [datas[0]], s, c1, nstep=per, state=st_out, sensordata=sd_out,
                          skip_checks=True)
                s[0] = st_out[0, -1]
        t = timed(periods, repeat)
    rate = calls * per / t.best
    rows.append(row("rollout", "rollout, one call per 10-step period, 1 car", rate,
                    "steps/s", rate / floor,
                    note=f"no Python per step, no controller; {spread(t)}"))
    return rows


# --------------------------------------------------------------------------- batch


def _assert_same(a: Sequence[RunResult], b: Sequence[RunResult]) -> None:
    for ra, rb in zip(a, b, strict=True):
        assert ra.scenario.name == rb.scenario.name
        for label, tra in ra.runs.items():
            np.testing.assert_array_equal(tra.state, rb.runs[label].state)
            np.testing.assert_array_equal(tra.inputs, rb.runs[label].inputs)


def batch_scenarios(horizon: float, count: int = 8) -> list[Scenario]:
    """``count`` (a multiple of 4) lane changes from start offsets 10 cm apart."""
    doc = {"name": "batch", "base": "lane_change", "set": {"horizon": horizon},
           "start_poses": {"x": [0.1 * i - 0.15 for i in range(4)],
                           "y": [0.1 * j - 0.05 for j in range(max(1, count // 4))],
                           "relative": True}}
    return [p.scenario for p in sweep_points(parse_sweep(doc))]


def bench_batch(horizons: Sequence[float], repeat: int, workers: int) -> list[Row]:
    rows = []
    cold_done = False
    target = at_least(1.8) if workers == 2 else at_least(0.9 * workers)
    for horizon in horizons:
        scs = batch_scenarios(horizon)
        ts = timed(lambda scs=scs: [run_scenario(sc) for sc in scs], repeat, "wall")
        serial = ts.result
        rows.append(row("batch", f"8 x lane_change {horizon:g} s, serial", ts.best, "s",
                        note=f"plant both; wall time; {spread(ts)}"))
        if not cold_done:
            t0 = time.perf_counter()
            cold = run_batch(scs, workers=workers)
            t_cold = time.perf_counter() - t0
            _assert_same(serial, cold)
            rows.append(row("batch", f"  run_batch {workers} workers, cold (1st pool)", t_cold,
                            "s", ts.best / t_cold, target,
                            f"fork server start + imports included; single timing; {load()}"))
            cold_done = True
        tw = timed(lambda scs=scs: run_batch(scs, workers=workers), repeat, "wall")
        _assert_same(serial, tw.result)  # type: ignore[arg-type]
        rows.append(row("batch", f"  run_batch {workers} workers, new pool per call", tw.best,
                        "s", ts.best / tw.best, target,
                        f"results identical to serial; {spread(tw)}; {load()}"))
        with BatchPool(workers) as pool:
            run_batch(scs[:workers], pool=pool)  # start the workers
            tp = timed(lambda scs=scs, pool=pool: run_batch(scs, pool=pool), repeat, "wall")
        _assert_same(serial, tp.result)  # type: ignore[arg-type]
        rows.append(row("batch", f"  run_batch {workers} workers, reused BatchPool", tp.best,
                        "s", ts.best / tp.best, target, f"{spread(tp)}; {load()}"))
    return rows


# --------------------------------------------------------------------------- kinematic


def bench_kinematic(names: Sequence[str], horizon: float | None, repeat: int,
                    ) -> tuple[list[Row], list[Row], dict[str, float]]:
    """Kinematic runs vs the physics run of each scenario, as ``run_scenario`` makes them.

    Also returns each scenario's total (the three runs, wall time) for the validate rows.
    """
    detail, totals = [], {}
    worst = {"kinematic-continuous": (0.0, ""), "kinematic-sampled": (0.0, "")}
    for name in names:
        sc = get_scenario(name)
        if horizon is not None and horizon < sc.horizon:
            sc = sc.with_(horizon=horizon)
        t0 = time.perf_counter()
        run_scenario(sc, "both")
        totals[name] = time.perf_counter() - t0
        plant = make_physics_plant(sc)
        runs = {
            "kinematic-continuous": lambda sc=sc: run_continuous(
                sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period),
            "kinematic-sampled": lambda sc=sc: run_sampled(
                sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                sc.horizon, sc.control_period, "kinematic-sampled"),
            "physics": lambda sc=sc, plant=plant: run_sampled(
                sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                sc.control_period, "physics"),
        }
        best = {label: timed(fn, repeat).best for label, fn in runs.items()}
        phys = best["physics"]
        for label in ("kinematic-continuous", "kinematic-sampled"):
            ratio = best[label] / phys
            detail.append(row("kinematic", f"{name} {sc.horizon:g} s: {label}", best[label],
                              "s", ratio, at_most(0.1), f"physics {phys:.3f} s"))
            if ratio > worst[label][0]:
                worst[label] = (ratio, name)
    summary = [row("kinematic", f"{label} / physics, worst of {len(names)} scenarios",
                   None, "", r, at_most(0.1), f"worst: {n}; all in the second table")
               for label, (r, n) in worst.items()]
    return summary, detail, totals


# --------------------------------------------------------------------------- validate


def bench_validate(quick: bool, workers: int, floor: float,
                   serial_totals: dict[str, float]) -> list[Row]:
    cmd = [sys.executable, "-m", "carsim.cli", "validate"]
    horizon = 10.0 if quick else None
    if horizon is not None:
        cmd += ["--horizon", f"{horizon:g}"]
    env = dict(os.environ,
               PYTHONPATH=str(CARSIM_ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=CARSIM_ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    scs = []
    for name in SCENARIOS:
        sc = get_scenario(name)
        if horizon is not None:
            sc = sc.with_(horizon=horizon)
        if sc.tolerances:
            scs.append(sc)
    steps = sum(sc.horizon / sc.physics.timestep for sc in scs)
    summary = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else "no output"
    rows = [row("validate", "carsim validate" + (" --horizon 10" if quick else ""), wall, "s",
                wall * floor / steps,
                note=f"exit {proc.returncode} ({summary}); ratio = wall / mj_step time of its"
                     f" {steps:,.0f} physics steps; single timing; {load()}")]
    t0 = time.perf_counter()
    out = run_batch(scs, "both", workers=workers, errors="return")
    bwall = time.perf_counter() - t0
    failed = sum(1 for r in out if not isinstance(r, RunResult))
    missing = [sc for sc in scs if sc.name not in serial_totals or horizon is not None]
    for sc in missing:
        t1 = time.perf_counter()
        run_scenario(sc, "both")
        serial_totals = {**serial_totals, sc.name: time.perf_counter() - t1}
    serial = sum(serial_totals[sc.name] for sc in scs)
    rows.append(row("validate", f"  same runs via run_batch, {workers} workers", bwall, "s",
                    serial / bwall,
                    note=f"ratio = serial run_scenario total {serial:.2f} s / batch;"
                         f" {failed} failed; bounded by the longest run (circle); {load()}"))
    return rows


# --------------------------------------------------------------------------- render


class _QposPlant:
    """A MujocoPlant that also offers ``qpos()``, the hook ``run_sampled`` logs for render.

    Used only when :class:`MujocoPlant` has no ``qpos`` method of its own.
    """

    def __init__(self, plant: MujocoPlant) -> None:
        self._plant = plant
        self.params = plant.params

    def __getattr__(self, name: str) -> object:
        return getattr(self._plant, name)

    def qpos(self) -> np.ndarray:
        return self._plant.data.qpos.copy()


def _qpos_factory(sc: Scenario) -> object:
    return _QposPlant(make_physics_plant(sc))  # type: ignore[arg-type]


def bench_render(seconds: float) -> list[Row]:
    try:
        from carsim import render
    except ImportError as exc:
        return [row("render", "render_video", None, "", note=f"skipped: no carsim.render ({exc})")]
    fn = getattr(render, "render_video", None)
    if fn is None:
        return [row("render", "render_video", None, "",
                    note="skipped: carsim.render has no render_video yet")]
    sc = get_scenario("lane_change").with_(horizon=seconds)
    own_qpos = callable(getattr(MujocoPlant, "qpos", None))
    result = run_scenario(sc, "both", physics_factory=make_physics_plant if own_qpos
                          else _qpos_factory)  # type: ignore[arg-type]
    wrapped = "" if own_qpos else "; qpos logged by a wrapper (MujocoPlant has no qpos())"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mp4"
        t0 = time.perf_counter()
        try:
            info = fn(result.runs["physics"], path, ghost=result.runs["kinematic-sampled"],
                      fps=30, speedup=1.0, width=640, height=480, progress=False)
        except Exception as exc:  # no GL context, no ffmpeg, ...
            return [row("render", "render_video", None, "",
                        note=f"skipped: {type(exc).__name__}: {exc}"[:160])]
        wall = time.perf_counter() - t0
    frames = getattr(info, "frames", None) or round(30 * seconds)
    rows = []
    render_s = getattr(info, "render_seconds", None)
    if render_s:
        rows.append(row("render", "render frames (pose, draw, read back, overlay)",
                        frames / render_s, "frames/s",
                        note=f"640x480, {frames} frames, MUJOCO_GL="
                             f"{os.environ.get('MUJOCO_GL', 'default')}{wrapped}"))
    rows.append(row("render", "render + encode, wall (render_video)", frames / wall,
                    "frames/s", note=f"{wall:.2f} s incl. set-up; encode wait "
                                     f"{getattr(info, 'encode_wait', math.nan):.2f} s"))
    return rows


# --------------------------------------------------------------------------- table


def fmt_value(v: float | None) -> str:
    if v is None:
        return "-"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.3g}" if abs(v) >= 0.01 else f"{v:.2e}"


def markdown(rows: Sequence[Row]) -> str:
    head = ("name", "value", "unit", "ratio", "target", "result", "note")
    cells = [head] + [
        (r.name, fmt_value(r.value), r.unit, "-" if r.ratio is None else f"{r.ratio:.2f}x",
         r.target or "-", "-" if r.ok is None else ("pass" if r.ok else "MISS"), r.note)
        for r in rows]
    w = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = ["| " + " | ".join(f"{c[i]:<{w[i]}}" for i in range(len(head))) + " |"
             for c in cells]
    lines.insert(1, "|" + "|".join("-" * (w[i] + 2) for i in range(len(head))) + "|")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs and fewer repeats")
    ap.add_argument("--repeat", type=int, help="timings per measurement (default 5, quick 3)")
    ap.add_argument("--workers", type=int, default=available_cores(),
                    help=f"batch workers (default: the {available_cores()} available cores)")
    ap.add_argument("--only", help=f"comma-separated sections of {','.join(SECTIONS)}")
    ap.add_argument("--out", type=Path, help="also write the tables (Markdown) to this file")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="clock of the single-process timings (default cpu: this process's"
                         " CPU time, robust to other load; parallel rows always use wall)")
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = args.clock
    only = set(args.only.split(",")) if args.only else set(SECTIONS)
    unknown = only - set(SECTIONS)
    if unknown:
        ap.error(f"unknown sections {sorted(unknown)}; choose from {', '.join(SECTIONS)}")
    quick = args.quick
    repeat = args.repeat or (3 if quick else 5)

    t_start = time.perf_counter()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    rows: list[Row] = []
    floor_rows, floor = bench_floor(5000 if quick else 20000, repeat)
    if "floor" in only:
        rows += floor_rows
    if "loop" in only:
        rows += bench_loop(5.0 if quick else 20.0, repeat, floor)
    if "rollout" in only:
        rows += bench_rollout(2000 if quick else 10000, 8, repeat, floor)
    if "batch" in only:
        rows += bench_batch([5.0] if quick else [10.0, 40.0], max(1, repeat // 2 + 1),
                            args.workers)
    detail: list[Row] = []
    totals: dict[str, float] = {}
    if "kinematic" in only or "validate" in only:
        names = ["lane_change", "parking"] if quick else list(SCENARIOS)
        summary, detail, totals = bench_kinematic(
            names, 40.0 if quick else None, 1 if quick else max(1, repeat // 2))
        if "kinematic" in only:
            rows += summary
    if "validate" in only:
        rows += bench_validate(quick, args.workers, floor, totals)
    if "render" in only:
        rows += bench_render(3.0 if quick else 10.0)

    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    header = (f"carsim benchmark{' (--quick)' if quick else ''}: {platform.node()},"
              f" {available_cores()} cores, Python {platform.python_version()}, MuJoCo"
              f" {mujoco.__version__}; best of {repeat} unless noted; single-process"
              f" timings on the {CLOCK} clock, batch/validate/render on the wall clock;"
              f" ratios against the floor {floor:,.0f} steps/s measured in this run;"
              f" total {time.perf_counter() - t_start:.0f} s; load average (1 min)"
              f" {load0:.2f} at start, {load1:.2f} at end")
    text = header + "\n\n" + markdown(rows)
    if detail and "kinematic" in only:
        text += "\n\nKinematic vs physics wall time, per scenario:\n\n" + markdown(detail)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
