"""Where the time of a scenario run goes: MuJoCo stepping vs the Python around it.

Profiles each run of a scenario on its own -- the physics run (``run_sampled`` with the
MuJoCo plant, its construction included), and with ``--plant both`` also the sampled
kinematic run and the continuous-time one -- with pyinstrument (a sampling profiler that
also sees C functions such as ``mj_step1``), and books every sample into one category by
its call stack, innermost frame first:

=================================  =====================================================
mj_step (MuJoCo C)                 ``mj_step`` / ``mj_step1`` / ``mj_step2``
MuJoCo other                       ``mj_forward``, ``mj_resetData*``, other ``mj*`` calls
plant per-step Python              ``MujocoPlant._run``: ctrl of the command profile
                                   at every physics step, contact-count check
plant per-period                   ``advance`` / ``_finish`` / ``_measure``: warning and
                                   pose checks, heading unwrap, the Measurement
plant build/settle/reset           ``MujocoPlant.__init__`` (model compile, settling)
controller law                     ``DFLController.update`` and what it calls (flatness
                                   terms, decoupling matrix), except the reference
controller reference sample        ``Reference.sample`` called by the controller
log: true_state/diagnostics        the plant's ``true_state`` / ``diagnostics`` / ``qpos``
                                   (for the kinematic plant: ``CarState`` validation)
log: loop (run_sampled)            the loop body of ``simulate.run_sampled`` itself (array
                                   writes, the time-stamped Measurement, progress)
log: reference samples             ``sample_array`` of the whole grid after the run
kinematic plant RK4                ``KinematicPlant.advance`` (with ``Command.speed``, ...)
continuous: solve_ivp              scipy's DOP853 stepping, with the law at every stage
continuous: dense output           ``OdeSolution`` evaluated at every grid point
continuous: grid loops             ``run_continuous``'s own loops (segment search, inputs)
other                              the rest
=================================  =====================================================

A profiler slows Python calls more than C calls, so shares of Python categories come out
somewhat high; ``benchmarks/bench.py`` gives the unprofiled split (closed loop vs replay).

Usage::

    python benchmarks/profile_run.py                          # parking, 100 s, physics
    python benchmarks/profile_run.py --period 0.001 --horizon 20   # control every step
    python benchmarks/profile_run.py --plant both             # + both kinematic runs
    python benchmarks/profile_run.py --scenario circle --horizon 100 --tree
    python benchmarks/profile_run.py --html /tmp/profile.html

Without pyinstrument it falls back to cProfile (booking by function, not by stack; the
numbers are then inflated much more for small Python functions).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from carsim.experiment import make_physics_plant
from carsim.kinematic_plant import KinematicPlant
from carsim.scenario import Scenario, get_scenario
from carsim.simulate import run_continuous, run_sampled

CATEGORIES = (
    "mj_step (MuJoCo C)",
    "MuJoCo other",
    "plant per-step Python",
    "plant per-period",
    "plant build/settle/reset",
    "controller law",
    "controller reference sample",
    "log: true_state/diagnostics",
    "log: loop (run_sampled)",
    "log: reference samples",
    "kinematic plant RK4",
    "continuous: solve_ivp",
    "continuous: dense output",
    "continuous: grid loops",
    "other",
)

_PHYSICS_FN = {
    "_run": "plant per-step Python", "servo_targets": "plant per-step Python",
    "linkage_targets": "plant per-step Python", "drive_target": "plant per-step Python",
    "_taus": "plant per-step Python", "_check_contacts": "plant per-step Python",
    "check": "plant per-step Python",  # ContactWatch.check, from the per-step loop
    "advance": "plant per-period", "_finish": "plant per-period",
    "_measure": "plant per-period",
    "check_pose": "plant per-period", "warning_text": "plant per-period",
    "true_state": "log: true_state/diagnostics", "diagnostics": "log: true_state/diagnostics",
    "qpos": "log: true_state/diagnostics",
}
_KINEMATIC_FN = {
    "advance": "kinematic plant RK4",
    "true_state": "log: true_state/diagnostics", "diagnostics": "log: true_state/diagnostics",
    "_measure": "log: true_state/diagnostics",
}

Stack = list[tuple[str, str]]


def _norm(path: str) -> str:
    return path.replace("\\", "/")


def _in_physics(path: str) -> bool:
    """Whether a (normalized) source path is a module of the MuJoCo plant."""
    return "carsim/physics/" in path


def _frame_rule(name: str, p: str, stack: Stack, i: int) -> str | None:
    """Category of frame ``i`` of ``stack`` (name, normalized path), None for its caller's."""
    def under(file_end: str, fn: str | None = None) -> bool:
        return any(q.endswith(file_end) and (fn is None or f.rsplit(".", 1)[-1] == fn)
                   for f, q in stack[:i])

    if p == "<built-in>" or "site-packages/mujoco" in p:
        if name.startswith("mj_step"):
            return "mj_step (MuJoCo C)"
        if name.startswith(("mj", "mju_")):
            return "MuJoCo other"
        return None
    if _in_physics(p):
        return _PHYSICS_FN.get(name)  # helpers (_psi_of, ...) go to their caller
    if p.endswith("carsim/kinematic_plant.py"):
        return _KINEMATIC_FN.get(name)
    if "carsim/references/" in p:
        return ("controller reference sample" if under("carsim/controller.py")
                else "log: reference samples")
    if p.endswith("carsim/controller.py"):
        return "controller law"
    if p.endswith(("carsim/flatness.py", "carsim/kinematics.py", "carsim/errors.py")):
        return "controller law" if under("carsim/controller.py") else None
    if "scipy/integrate" in p:
        return ("continuous: solve_ivp" if under("scipy/integrate/_ivp/ivp.py", "solve_ivp")
                else "continuous: dense output")
    if p.endswith("carsim/simulate.py"):
        if name == "run_continuous":
            return "continuous: grid loops"
        if name == "run_sampled":
            return "log: loop (run_sampled)"
        return None  # rhs_track, speed_event: booked with their caller (scipy)
    return None


def _is_build(function: str, path: str) -> bool:
    """Frames under which everything is plant construction (model compile, settling)."""
    name = function.rsplit(".", 1)[-1]
    p = _norm(path)
    return ((p.endswith("carsim/experiment.py") and name == "make_physics_plant")
            or (_in_physics(p) and name in ("__init__", "build_model", "settle")))


def _classify(stack: Stack) -> str:
    if any(_is_build(f, p) for f, p in stack):
        return "plant build/settle/reset"
    norm = [(f.rsplit(".", 1)[-1], _norm(p)) for f, p in stack]
    for i in range(len(norm) - 1, -1, -1):
        cat = _frame_rule(norm[i][0], norm[i][1], stack, i)
        if cat is not None:
            return cat
    return "other"


def _book_pyinstrument(root) -> dict[str, float]:
    """Self time of every frame of a pyinstrument tree, booked by call stack."""
    out: dict[str, float] = defaultdict(float)

    def walk(frame, stack: Stack) -> None:
        here = stack + [(frame.function or "", frame.file_path or "")]
        self_time = frame.time - sum(c.time for c in frame.children)
        if self_time > 0.0:
            out[_classify(here)] += self_time
        for child in frame.children:
            walk(child, here)

    walk(root, [])
    return out


def _book_cprofile(stats) -> dict[str, float]:
    """Fallback: cProfile's own time by function, with its main caller as the stack."""
    out: dict[str, float] = defaultdict(float)
    for (path, _, function), (_, _, tottime, _, callers) in stats.stats.items():
        if path == "~":  # a built-in
            function = function.strip("<>").split(" ")[-1]
            path = "<built-in>"
        stack: Stack = []
        if callers:
            cpath, _, cfunction = max(callers, key=lambda c: callers[c][2])
            stack.append((cfunction, cpath))
        stack.append((function, path))
        out[_classify(stack)] += tottime
    return out


def profile(fn: Callable[[], object], interval: float = 0.0005, engine: str = "auto",
            ) -> tuple[dict[str, float], float, object | None]:
    """Run ``fn`` under a profiler.

    Returns
    -------
    seconds by category, wall time [s], the pyinstrument Profiler (None with cProfile)
    """
    if engine in ("auto", "pyinstrument"):
        try:
            from pyinstrument import Profiler
        except ImportError:
            if engine == "pyinstrument":
                raise
        else:
            prof = Profiler(interval=interval)
            t0 = time.perf_counter()
            prof.start()
            fn()
            prof.stop()
            wall = time.perf_counter() - t0
            return _book_pyinstrument(prof.last_session.root_frame()), wall, prof
    import cProfile
    import pstats

    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    fn()
    pr.disable()
    wall = time.perf_counter() - t0
    return _book_cprofile(pstats.Stats(pr)), wall, None


def table(booked: dict[str, float], steps: int, periods: int) -> str:
    """Markdown table: seconds, share, microseconds per physics step and per period."""
    total = sum(booked.values())
    rows = ["| where | s | share | µs / physics step | µs / control period |",
            "|---|---:|---:|---:|---:|"]
    for cat in CATEGORIES:
        s = booked.get(cat, 0.0)
        if s <= 0.0005 * total:
            continue
        rows.append(f"| {cat} | {s:.3f} | {100 * s / total:5.1f} % | {1e6 * s / steps:.2f} |"
                    f" {1e6 * s / periods:.1f} |")
    rows.append(f"| **total (sampled)** | {total:.3f} | 100.0 % | {1e6 * total / steps:.2f} |"
                f" {1e6 * total / periods:.1f} |")
    return "\n".join(rows)


def runs_of(sc: Scenario, plant: str) -> dict[str, Callable[[], object]]:
    """The runs ``run_scenario`` makes for ``plant``, as separate callables."""
    out: dict[str, Callable[[], object]] = {}
    if plant in ("physics", "both"):
        def physics() -> object:
            p = make_physics_plant(sc)
            return run_sampled(sc.controller(), p, sc.initial, sc.u1, sc.p1, sc.horizon,
                               sc.control_period, "physics")
        out["physics"] = physics
    if plant in ("kinematic", "both"):
        out["kinematic-sampled"] = lambda: run_sampled(
            sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1, sc.horizon,
            sc.control_period, "kinematic-sampled")
        out["kinematic-continuous"] = lambda: run_continuous(
            sc.controller(), sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="parking", help="built-in scenario (default parking)")
    ap.add_argument("--horizon", type=float, help="override the horizon [s]")
    ap.add_argument("--period", type=float, help="override the control period [s]")
    ap.add_argument("--plant", choices=("physics", "both", "kinematic"), default="physics")
    ap.add_argument("--interval", type=float, default=0.0005,
                    help="pyinstrument sampling interval [s] (default 0.0005)")
    ap.add_argument("--engine", choices=("auto", "pyinstrument", "cprofile"), default="auto")
    ap.add_argument("--tree", action="store_true", help="also print pyinstrument's call trees")
    ap.add_argument("--html", type=Path, help="write pyinstrument's HTML report of the first"
                                              " run here")
    args = ap.parse_args(argv)

    sc: Scenario = get_scenario(args.scenario)
    changes: dict[str, object] = {}
    if args.horizon is not None:
        changes["horizon"] = args.horizon
    if args.period is not None:
        changes["control_period"] = args.period
    if changes:
        sc = sc.with_(**changes)
    steps = round(sc.horizon / sc.physics.timestep)
    periods = round(sc.horizon / sc.control_period)

    # Warm-up (imports, first model compile) outside the profiles.
    short = sc.with_(horizon=sc.control_period * 10, steady_window=None)
    for fn in runs_of(short, args.plant).values():
        fn()
    print(f"# profile of {sc.name!r}: {sc.horizon:g} s, control period {sc.control_period:g}"
          f" s, physics timestep {sc.physics.timestep:g} s: {steps} physics steps,"
          f" {periods} control periods")
    walls = {}
    for i, (label, fn) in enumerate(runs_of(sc, args.plant).items()):
        booked, wall, prof = profile(fn, args.interval, args.engine)
        walls[label] = wall
        engine = "pyinstrument" if prof is not None else "cProfile"
        print(f"\n## {label} ({engine}, wall {wall:.3f} s under the profiler)\n")
        print(table(booked, steps, periods))
        mj = booked.get("mj_step (MuJoCo C)", 0.0)
        total = sum(booked.values())
        if mj > 0.0:
            print(f"\nmj_step share {100 * mj / total:.1f} %: the run is {total / mj:.2f}x its"
                  f" bare stepping time ({steps / mj:,.0f} steps/s inside mj_step,"
                  f" {steps / total:,.0f} physics steps/s overall)")
        if prof is not None and args.tree:
            print()
            print(prof.output_text(unicode=False, color=False))
        if prof is not None and args.html is not None and i == 0:
            args.html.write_text(prof.output_html())
            print(f"HTML profile: {args.html}")
    if "physics" in walls and len(walls) > 1:
        print("\nwall under the profiler, relative to the physics run: "
              + ", ".join(f"{k} {v / walls['physics']:.2f}x" for k, v in walls.items()
                          if k != "physics"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
