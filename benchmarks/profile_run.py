"""Where the time of a physics run goes: MuJoCo stepping vs Python around it.

Profiles ``run_scenario(scenario, plant)`` with pyinstrument (a sampling profiler: it sees
C functions such as ``mj_step1`` too, and does not inflate small Python calls the way
cProfile does) and books every sample into one category by its call stack, innermost
frame first:

=============================  =========================================================
mj_step (MuJoCo C)             ``mj_step`` / ``mj_step1`` / ``mj_step2``
MuJoCo other                   ``mj_forward``, ``mj_resetData*``, other ``mj*`` calls
plant per-step Python          ``MujocoPlant._run_servo`` (ctrl mapping of the command
                               profile at every physics step, contact-count check)
plant per-period               ``advance`` / ``_finish`` / ``_measure`` (warning and pose
                               checks, heading unwrap, the Measurement)
plant build/settle/reset       ``MujocoPlant.__init__``, ``build_model``, ``_settle``,
                               ``reset``
controller law                 ``DFLController.update`` and what it calls (flatness terms,
                               decoupling matrix), except the reference
controller reference sample    ``Reference.sample`` called by the controller
log: true_state/diagnostics    ``MujocoPlant.true_state``, ``diagnostics``, ``qpos``
log: loop (run_sampled)        the loop body of ``simulate.run_sampled`` itself (array
                               writes, the time-stamped Measurement, progress)
log: reference samples         ``sample_array`` of the whole grid at the end of the run
kinematic runs                 ``run_continuous`` (scipy DOP853) and the kinematic plant
metrics                        ``carsim.metrics``
other                          the rest (imports, Trajectory construction, ...)
=============================  =========================================================

Usage::

    python benchmarks/profile_run.py                          # parking, 100 s, physics
    python benchmarks/profile_run.py --period 0.001           # control at every step
    python benchmarks/profile_run.py --scenario circle --horizon 100 --tree
    python benchmarks/profile_run.py --plant both --html /tmp/profile.html

Without pyinstrument it falls back to cProfile (booking by function, not by stack; the
numbers are then inflated for small Python functions).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from carsim.experiment import RunResult, run_scenario  # noqa: E402
from carsim.scenario import Scenario, get_scenario  # noqa: E402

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
    "kinematic runs",
    "metrics",
    "other",
)
#: Categories whose cost scales with physics steps, and with control instants.
PER_STEP = ("mj_step (MuJoCo C)", "plant per-step Python")

_PHYSICS_FN = {
    "_run_servo": "plant per-step Python", "_run_linkage": "plant per-step Python",
    "_taus": "plant per-step Python", "_check_contacts": "plant per-step Python",
    "advance": "plant per-period", "_finish": "plant per-period",
    "_measure": "plant per-period", "advance_reference": "plant per-period",
    "true_state": "log: true_state/diagnostics", "diagnostics": "log: true_state/diagnostics",
    "qpos": "log: true_state/diagnostics",
}


def _frame_rule(function: str, path: str, in_controller: bool) -> str | None:
    """Category of one frame, or None to look at its caller."""
    name = function.rsplit(".", 1)[-1]
    p = path.replace("\\", "/")
    if p == "<built-in>" or "site-packages/mujoco" in p:
        if name.startswith("mj_step"):
            return "mj_step (MuJoCo C)"
        if name.startswith(("mj", "mju_")):
            return "MuJoCo other"
        return None
    if p.endswith("carsim/physics.py"):
        return _PHYSICS_FN.get(name)  # helpers (_psi_of, ...) go to their caller
    if p.endswith("carsim/references.py"):
        return "controller reference sample" if in_controller else "log: reference samples"
    if p.endswith(("carsim/controller.py", "carsim/flatness.py", "carsim/kinematics.py")):
        return "controller law"
    if p.endswith(("carsim/kinematic_plant.py",)) or "scipy/integrate" in p:
        return "kinematic runs"
    if p.endswith("carsim/simulate.py"):
        return "kinematic runs" if name in ("run_continuous", "rhs_track", "rhs_coast",
                                            "speed_event") else "log: loop (run_sampled)"
    if p.endswith("carsim/metrics.py"):
        return "metrics"
    return None


def _book_pyinstrument(root) -> dict[str, float]:
    """Self time of every frame of a pyinstrument tree, booked by call stack."""
    out: dict[str, float] = defaultdict(float)

    def walk(frame, stack: list[tuple[str, str]]) -> None:
        here = stack + [(frame.function or "", frame.file_path or "")]
        self_time = frame.time - sum(c.time for c in frame.children)
        if self_time > 0.0:
            out[_classify(here)] += self_time
        for child in frame.children:
            walk(child, here)

    walk(root, [])
    return out


def _is_build(function: str, path: str) -> bool:
    """Frames under which everything is plant construction (model compile, settling)."""
    name = function.rsplit(".", 1)[-1]
    p = path.replace("\\", "/")
    return ((p.endswith("carsim/experiment.py") and name == "make_physics_plant")
            or (p.endswith("carsim/physics.py")
                and name in ("__init__", "build_model", "_settle", "reset")))


def _classify(stack: list[tuple[str, str]]) -> str:
    if any(_is_build(f, p) for f, p in stack):
        return "plant build/settle/reset"
    in_ctrl = [any(p.endswith("carsim/controller.py") for _, p in stack[:i])
               for i in range(len(stack))]
    for i in range(len(stack) - 1, -1, -1):
        function, path = stack[i]
        cat = _frame_rule(function, path, in_ctrl[i])
        if cat is not None:
            return cat
    return "other"


def _book_cprofile(stats) -> dict[str, float]:
    """Fallback: cProfile's own time by function (no stack context)."""
    out: dict[str, float] = defaultdict(float)
    for (path, _, function), (_, _, tottime, _, callers) in stats.stats.items():
        if path == "~":  # built-in: book it with its main caller
            name = function.strip("<>").split(" ")[-1]
            cat = _frame_rule(name, "<built-in>", False)
            if cat is None and callers:
                (cpath, _, cfunction) = max(callers, key=lambda c: callers[c][2])
                cat = _frame_rule(cfunction, cpath, False)
        elif _is_build(function, path):
            cat = "plant build/settle/reset"
        else:
            cat = _frame_rule(function, path, False)
        out[cat or "other"] += tottime
    return out


def profile(fn: Callable[[], RunResult], interval: float = 0.0005,
            engine: str = "auto") -> tuple[RunResult, dict[str, float], float, object | None]:
    """Run ``fn`` under a profiler.

    Returns
    -------
    result, seconds by category, wall time [s], the pyinstrument Profiler (or None)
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
            result = fn()
            prof.stop()
            wall = time.perf_counter() - t0
            return result, _book_pyinstrument(prof.last_session.root_frame()), wall, prof
    import cProfile
    import pstats

    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    result = fn()
    pr.disable()
    wall = time.perf_counter() - t0
    return result, _book_cprofile(pstats.Stats(pr)), wall, None


def table(booked: dict[str, float], steps: int, periods: int) -> str:
    """Markdown table: seconds, share, microseconds per physics step and per period."""
    total = sum(booked.values())
    rows = ["| where | s | share | µs / physics step | µs / control period |",
            "|---|---:|---:|---:|---:|"]
    for cat in CATEGORIES:
        s = booked.get(cat, 0.0)
        if s <= 0.0:
            continue
        rows.append(f"| {cat} | {s:.3f} | {100 * s / total:5.1f} % | {1e6 * s / steps:.2f} |"
                    f" {1e6 * s / periods:.1f} |")
    rows.append(f"| **total (sampled)** | {total:.3f} | 100.0 % | {1e6 * total / steps:.2f} |"
                f" {1e6 * total / periods:.1f} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="parking", help="built-in scenario (default parking)")
    ap.add_argument("--horizon", type=float, help="override the horizon [s]")
    ap.add_argument("--period", type=float, help="override the control period [s]")
    ap.add_argument("--plant", choices=("physics", "both", "kinematic"), default="physics")
    ap.add_argument("--interval", type=float, default=0.0005,
                    help="pyinstrument sampling interval [s] (default 0.0005)")
    ap.add_argument("--engine", choices=("auto", "pyinstrument", "cprofile"), default="auto")
    ap.add_argument("--tree", action="store_true", help="also print pyinstrument's call tree")
    ap.add_argument("--html", type=Path, help="write pyinstrument's HTML report here")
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

    # Warm-up (imports, first model compile) outside the profile.
    run_scenario(sc.with_(horizon=sc.control_period * 10), args.plant)
    result, booked, wall, prof = profile(lambda: run_scenario(sc, args.plant),
                                         args.interval, args.engine)
    engine = "pyinstrument" if prof is not None else "cProfile"
    print(f"# profile of run_scenario({sc.name!r}, plant={args.plant!r}):"
          f" {sc.horizon:g} s, control period {sc.control_period:g} s,"
          f" physics timestep {sc.physics.timestep:g} s ({engine})\n")
    print(f"{steps} physics steps, {periods} control periods; wall {wall:.3f} s under the"
          f" profiler; run wall times: "
          + ", ".join(f"{k} {v:.3f} s" for k, v in result.wall_time.items()) + "\n")
    print(table(booked, steps, periods))
    mj = booked.get("mj_step (MuJoCo C)", 0.0)
    total = sum(booked.values())
    if mj > 0.0:
        print(f"\nmj_step share {100 * mj / total:.1f} %: the run is {total / mj:.2f}x the"
              f" bare stepping time ({steps / mj:,.0f} steps/s inside mj_step,"
              f" {steps / total:,.0f} physics steps/s overall)")
    if prof is not None:
        if args.tree:
            print()
            print(prof.output_text(unicode=False, color=False))
        if args.html is not None:
            args.html.write_text(prof.output_html())
            print(f"HTML profile: {args.html}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
