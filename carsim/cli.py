"""The ``carsim`` command line: ``list``, ``run``, ``validate``, ``sweep``, ``compare``.

Scenario scripts under ``scenarios/`` call :func:`scenario_main`, which takes the same
options as ``carsim run``. Everything a run needs is checked before the simulation starts
(:func:`plan_run`): the scenario, the options, the memory and video budget, the OpenGL
backend when a video is asked for, and the report folder (locked, writable, with room).
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, cast

import numpy as np

from carsim.console import Progress, ProgressFn, format_table
from carsim.controllers import DFL_KIND
from carsim.errors import CarsimError, ConfigurationError
from carsim.experiment import RunFailedError, RunResult, run_scenario
from carsim.metric_names import check_tolerance_names, metric_names
from carsim.metrics import Check, check_tolerances
from carsim.outputs import claim, default_destination
from carsim.overrides import (
    Override,
    add_set_option,
    cli_overrides,
    describe_overrides,
    overrides_record,
    resolve_with_overrides,
)
from carsim.plant import Plant
from carsim.preflight import (
    MAX_FPS,
    Budget,
    check_budget,
    estimate,
    prepare_gl,
    video_frames,
)
from carsim.roster import ALIASES, DEFAULT_PLANTS, ROSTER, parse_plants, plant_key
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.units import format_against, format_bound
from carsim.version import __version__

if TYPE_CHECKING:
    from carsim.render import CameraName
    from carsim.viewer import ViewedPlant

#: Longest default video [s]; longer runs are sped up to fit.
DEFAULT_VIDEO_SECONDS = 100.0

#: Exit statuses of ``carsim`` and the scenario scripts.
EXIT_PASSED = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3
EXIT_INTERRUPTED = 130

EXIT_HELP = f"""exit status:
  {EXIT_PASSED}    passed: every run completed and every check passed
  {EXIT_CHECK_FAILED}    a check failed (a metric above its tolerance)
  {EXIT_BAD_INPUT}    bad input: invalid option or scenario, a limit exceeded, or a refused
       report folder; nothing was simulated
  {EXIT_RUN_FAILED}    a run failed (singular controller, unstable physics); its report has
       "status": "failed" and says where and why
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C); the previous report is kept

Reports go to renders/<scenario>/ under the working directory unless --out says otherwise.
carsim replaces only folders it wrote (marked by a .carsim-report file); anything else is
refused unless --force."""

#: Exit statuses of a scenario script (it shows a scenario; it does not gate on checks).
SCRIPT_EXIT_HELP = (f"exit status: {EXIT_PASSED} the run completed (checks are reported, not"
                    f" gated: use carsim run), {EXIT_BAD_INPUT} bad input, {EXIT_RUN_FAILED}"
                    f" the run failed, {EXIT_INTERRUPTED} interrupted")


class UsageError(CarsimError):
    """The command line does not parse (unknown option, missing or malformed value)."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are :class:`UsageError` (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")


def _progress(enabled: bool) -> Callable[[str], ProgressFn] | None:
    """A factory of progress callbacks for the simulation runs (on stderr), or None."""
    if not enabled:
        return None

    def factory(label: str) -> ProgressFn:
        bar: Progress | None = None

        def report(t: float, horizon: float) -> None:
            nonlocal bar
            if bar is None:
                bar = Progress(f"  {label:<20}", horizon, "s", rate_unit="sim s/s")
            bar.update(t if t < horizon * 0.99 else horizon)

        return report

    return factory


def _plant_option(text: str) -> tuple[str, ...]:
    """``--plant``: the plant names, checked when the command line is parsed."""
    try:
        return parse_plants(text, "--plant")
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path,
                   help="report folder (default: renders/<scenario>/ in the working directory)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if it is a file or a folder carsim did not write")
    p.add_argument("--plant", metavar="NAME[,NAME...]", type=_plant_option,
                   help=f"which plants to run: {', '.join(ROSTER.names())}, or"
                        f" {', '.join(f'{a} (= {chr(44).join(v)})' for a, v in ALIASES.items())};"
                        " comma-separated (default: the scenario's plant, else both)")
    p.add_argument("--video", action=argparse.BooleanOptionalAction, default=True,
                   help="render the physics run to video.mp4 (default: on)")
    p.add_argument("--seed", type=int, help="seed of the measurement noise")
    p.add_argument("--horizon", type=float, help="override the length of the run [s]")
    p.add_argument("--fps", type=int, default=30,
                   help=f"video frame rate, 1..{MAX_FPS} (default 30)")
    p.add_argument("--speedup", type=float,
                   help=f"video playback speed-up (default: fit in {DEFAULT_VIDEO_SECONDS:g} s)")
    p.add_argument("--camera", choices=("chase", "overview"), default="chase",
                   help="video camera (default: chase)")
    p.add_argument("--size", default="640x480", help="video size WxH (default 640x480)")
    p.add_argument("--viewer", action="store_true",
                   help="watch the MuJoCo run live in MuJoCo's viewer (needs a display;"
                        " paced by --speedup, default real time)")
    add_set_option(p)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CarsimError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    return w, h


def _apply_overrides(sc: Scenario, args: argparse.Namespace) -> Scenario:
    if args.seed is not None:
        sc = sc.with_(physics=replace(sc.physics, seed=args.seed))
    if args.horizon is not None:
        before = sc.steady_window
        sc = sc.with_(horizon=args.horizon)
        if before is not None and sc.steady_window is None:
            print(f"carsim: note: the steady window of {before:g} s does not fit the"
                  f" {sc.horizon:g} s horizon; the steady error is taken over the last quarter"
                  f" ({sc.steady_seconds:g} s) instead")
    return sc


def run_banner(sc: Scenario, plant: str | Sequence[str],
               overrides: Sequence[Override] = ()) -> str:
    """What will run, from the scenario as it is (overrides included), in a few lines."""
    s = sc.initial
    period = sc.control_period
    shown = plant if isinstance(plant, str) else ", ".join(plant)
    lines = [
        f"carsim: running {sc.name!r} through plant(s): {shown}",
        f"  reference: {sc.reference.describe()}",
        f"  start: x = {s.x:g} m, y = {s.y:g} m, theta = {s.theta:g} rad, psi = {s.psi:g} rad,"
        f" u1(0) = {sc.u1:g} m/s",
        f"  horizon {sc.horizon:g} s, control every {period * 1e3:g} ms ({1.0 / period:g} Hz),"
        f" physics step {sc.physics.timestep * 1e3:g} ms, steady window {sc.steady_seconds:g} s",
        f"  car: L = {sc.params.L:g} m, M = {sc.params.M:.4g} rad",
    ]
    if sc.control.kind != DFL_KIND:
        lines.append(f"  controller: {sc.control.describe()}")
    sensor = sc.physics.sensor
    if not sensor.ideal:
        who = ("every sampled run (the continuous ideal run is noise-free)"
               if sc.physics.sensing == "shared" else
               "the MuJoCo car only (the ideal runs are noise-free)")
        lines.append(f"  sensing: {sensor.describe()}; applied to {who}"
                     f" [physics.sensing = {sc.physics.sensing!r}]")
    if overrides:
        lines.append(f"  --set: {describe_overrides(overrides)}")
    return "\n".join(lines)


@dataclass(frozen=True)
class RunPlan:
    """A run of ``carsim run``, checked before anything is simulated.

    Attributes
    ----------
    scenario : Scenario
        With the command line's overrides.
    plant : tuple of str
        The chosen plants (:func:`carsim.roster.parse_plants`).
    video : bool
        Whether a video will be rendered (needs a plant that can be rendered).
    width, height, fps : int
        Video size [px] and frame rate [frame/s].
    speedup : float
        Video playback speed-up.
    camera : str
        Video camera.
    out : Path
        Report folder.
    force : bool
        Replace ``out`` even if carsim did not write it.
    budget : Budget
        Memory and disk estimate.
    """

    scenario: Scenario
    plant: tuple[str, ...]
    video: bool
    width: int
    height: int
    fps: int
    speedup: float
    camera: str
    out: Path
    force: bool
    budget: Budget


def video_plant(plants: Sequence[str]) -> str | None:
    """The chosen plant whose run is rendered (the first that can be), or None."""
    return next((p for p in plants if ROSTER[p].video), None)


def _needs_video_plant(what: str) -> str:
    able = [p.name for p in ROSTER if p.video]
    return f"{what}: add {' or '.join(able)} to --plant"


def _check_viewer(plants: Sequence[str]) -> None:
    """Refuse ``--viewer`` where it cannot show anything, in one line, before any work."""
    from carsim.viewer import viewer_unavailable

    if video_plant(plants) is None:
        raise ConfigurationError(_needs_video_plant("--viewer shows the MuJoCo car"))
    reason = viewer_unavailable()
    if reason is not None:
        raise ConfigurationError(f"--viewer: {reason}; run without --viewer (the report and"
                                 " the video need no display)")


def _viewed_plant(sc: Scenario, speedup: float, shown: list[ViewedPlant],
                  plant: str) -> Callable[[Scenario], Plant]:
    """A factory of ``plant`` whose plant is shown live in the viewer (kept in ``shown``)."""
    from carsim.roster import resolve
    from carsim.viewer import ViewedPlant

    make = resolve(ROSTER[plant].factory)

    grid = np.linspace(0.0, sc.horizon, 2000)
    path = sc.reference.sample_array(grid)[:, 0, :]

    def factory(s: Scenario) -> Plant:
        shown.append(ViewedPlant(make(s), path, speedup))
        return shown[-1]

    return factory


def plan_run(sc: Scenario, args: argparse.Namespace) -> RunPlan:
    """Check every option of a run against the scenario, without simulating or writing.

    Raises
    ------
    CarsimError
        Any bad option, a tolerance the chosen plants cannot check, or a run above the
        memory or video limits.
    """
    check_tolerance_names(f"scenario {sc.name!r}", sc.tolerances,
                          sc.reference.goal is not None)
    plants = parse_plants(args.plant if args.plant is not None else sc.plants or DEFAULT_PLANTS,
                          "--plant")
    if not 1 <= args.fps <= MAX_FPS:
        raise ConfigurationError(f"--fps {args.fps} must lie in 1..{MAX_FPS} frame/s")
    if args.speedup is not None and not (math.isfinite(args.speedup) and args.speedup > 0):
        raise ConfigurationError(f"--speedup {args.speedup!r} must be a finite number > 0")
    width, height = _parse_size(args.size)
    video = bool(args.video) and video_plant(plants) is not None
    speedup = (args.speedup if args.speedup is not None
               else max(1.0, math.ceil(sc.horizon / DEFAULT_VIDEO_SECONDS)))
    prepare_gl(video)  # before anything imports mujoco
    if getattr(args, "viewer", False):
        _check_viewer(plants)
    frames = 0
    if video:
        from carsim.render import check_video_options

        check_video_options(width, height, args.fps, speedup, args.camera)
        frames = video_frames(sc.horizon, args.fps, speedup)
    budget = estimate(sc.horizon, sc.control_period, plants, frames, width * height)
    check_budget(budget, f"scenario {sc.name!r}")
    out = args.out if args.out is not None else default_destination(sc.name)
    return RunPlan(sc, plants, video, width, height, args.fps, speedup, args.camera, out,
                   bool(args.force), budget)


@functools.cache
def _shared_parser() -> argparse.ArgumentParser:
    return build_parser()


def plan_command(argv: Sequence[str]) -> RunPlan:
    """Parse ``carsim run ...`` arguments (without the ``run``) into a checked plan."""
    args = _shared_parser().parse_args(["run", *argv])
    sc = resolve_with_overrides(args.scenario, cli_overrides(args))
    return plan_run(_apply_overrides(sc, args), args)


def skipped_checks(sc: Scenario, plant: str | Sequence[str]) -> list[str]:
    """Tolerances of ``sc`` on metrics that a run through ``plant`` does not report."""
    have = metric_names(plant, sc.reference.goal is not None)
    return [name for name in sc.tolerances if name not in have]


def exit_status(result: RunResult) -> int:
    """The exit status of a finished run (see :data:`EXIT_HELP`)."""
    if result.failure is not None:
        return EXIT_RUN_FAILED
    checks = check_tolerances(result.scenario.name, result.metrics, result.scenario.tolerances)
    failed = [c for c in checks if c.metric in result.metrics and not c.passed]
    return EXIT_CHECK_FAILED if failed else EXIT_PASSED


def run_and_report(sc: Scenario, args: argparse.Namespace) -> RunResult:
    """Check, run a scenario, write its report folder (also for a failed run), print."""
    from carsim.report import summary_table, write_report

    plan = plan_run(sc, args)
    if plan.video:
        from carsim.render.gl import check_gl_context

        check_gl_context()
    with claim(plan.out, sc.name, force=plan.force,
               needed_bytes=plan.budget.disk_bytes) as dest:
        skipped = skipped_checks(sc, plan.plant)
        if skipped:
            print(f"carsim: checks skipped (plant {plant_key(plan.plant)!r} does not report"
                  f" their metrics; add plants with --plant): {', '.join(skipped)}")
        for stale in dest.stale_removed:
            print(f"carsim: removed {stale.name}, left in {stale.parent} by a killed run")
        overrides = cli_overrides(args)
        print(run_banner(sc, plan.plant, overrides))
        try:
            shown: list[ViewedPlant] = []
            viewed = video_plant(plan.plant)
            extra = ({viewed: _viewed_plant(sc, args.speedup or 1.0, shown, viewed)}
                     if getattr(args, "viewer", False) and viewed is not None else {})
            try:
                result = run_scenario(sc, plan.plant, progress=_progress(True),
                                      keep_partial=True, factories=extra)
            finally:
                for plant in shown:
                    plant.close()
        except RunFailedError as exc:
            result = exc.result
            print(f"\ncarsim: {exc}", file=sys.stderr)
        video = None
        if plan.video and result.failure is None:
            from carsim.physics import build_spec
            from carsim.render import reference_marks, render_video

            shown_run = ROSTER[cast(str, video_plant(plan.plant))].compared.label
            others = [ROSTER[p].compared.label for p in plan.plant
                      if ROSTER[p].compared.label != shown_run]
            ghost = result.runs.get(others[0]) if others else None

            def video(path: Path) -> None:
                info = render_video(result.runs[shown_run], path, ghost=ghost, fps=plan.fps,
                                    speedup=plan.speedup, width=plan.width,
                                    height=plan.height,
                                    camera=cast("CameraName", plan.camera), progress=None,
                                    spec=build_spec(sc.physics, sc.params),  # the car that ran
                                    **reference_marks(sc.reference))
                print(f"video: {info.frames} frames at {info.fps} fps,"
                      f" {plan.speedup:g}x speed-up")
        elif plan.video:
            print("video: skipped (the run failed)")
        elif args.video:
            print(f"video: skipped ({_needs_video_plant('needs the MuJoCo car')})")
        replaced = write_report(result, dest, video, overrides=overrides_record(overrides))
    if replaced.describe():
        print(f"carsim: {replaced.describe()}")
    print(summary_table(result))
    print(f"report: {plan.out}")
    return result


def _cmd_list(_: argparse.Namespace) -> int:
    width = max(len(n) for n in SCENARIOS)
    for name in SCENARIOS:
        print(f"{name:<{width}}  {get_scenario(name).description}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    sc = resolve_with_overrides(args.scenario, cli_overrides(args))
    return exit_status(run_and_report(_apply_overrides(sc, args), args))


def _format_checks(checks: Sequence[Check]) -> str:
    """The checks as a table, each value and tolerance in the unit that fits it (as ``run``
    prints them); a check a failed run could not make shows ``-``."""
    rows = [("scenario", "metric", "value", "tolerance", "result")]
    rows += [(c.scenario, c.metric,
              format_against(c.value, c.tolerance, c.unit) if math.isfinite(c.value) else "-",
              format_bound(c.tolerance, c.metric, c.unit),
              "PASS" if c.passed else "FAIL") for c in checks]
    return format_table(rows, right=(2, 3))


def _cmd_validate(args: argparse.Namespace) -> int:
    from carsim.batch import RunFailure, run_batch

    names = args.scenarios or list(SCENARIOS)
    overrides = cli_overrides(args)
    prepare_gl(video=False)  # the workers import mujoco and never render
    scenarios = []
    if overrides:
        print(f"carsim: every scenario with --set {describe_overrides(overrides)}",
              file=sys.stderr)
    for name in names:
        sc = resolve_with_overrides(name, overrides)
        if args.horizon is not None:
            sc = sc.with_(horizon=args.horizon)
        if not sc.tolerances:
            print(f"{sc.name}: no tolerances set, nothing to check", file=sys.stderr)
            continue
        check_budget(estimate(sc.horizon, sc.control_period, sc.plants or DEFAULT_PLANTS),
                     f"scenario {sc.name!r}")
        scenarios.append(sc)
    t0 = time.perf_counter()

    def done(count: int, total: int, sc: Scenario) -> None:
        print(f"{sc.name}: done ({count}/{total}, {time.perf_counter() - t0:.1f} s)",
              file=sys.stderr)

    checks: list[Check] = []
    run_failed = False
    outcomes = run_batch(scenarios, None, errors="return", progress=done) if scenarios else []
    for sc, outcome in zip(scenarios, outcomes, strict=True):
        if isinstance(outcome, RunFailure):
            print(f"{sc.name}: run failed: {outcome.error}", file=sys.stderr)
            run_failed = True
            checks += [Check(sc.name, m, math.nan, tol, "?") for m, tol in sc.tolerances.items()]
        else:
            checks += check_tolerances(sc.name, outcome.metrics, sc.tolerances)
    print(_format_checks(checks))
    failed = [c for c in checks if not c.passed]
    print(f"{len(checks) - len(failed)} passed, {len(failed)} failed")
    if run_failed:
        return EXIT_RUN_FAILED
    return EXIT_CHECK_FAILED if failed else EXIT_PASSED


def _cmd_compare(args: argparse.Namespace) -> int:
    from carsim.compare import compare, format_comparison

    doc, out = compare(args.reports, args.out, force=args.force, picture=args.picture)
    print(format_comparison(doc))
    print(f"comparison: {out}")
    return EXIT_PASSED


#: The top-level help's description (plain text: the help is not rendered as reST).
DESCRIPTION = ("carsim: validate a car-like robot's tracking controller (dynamic feedback"
               " linearization,\nsteering limited to |psi| <= M) on the ideal kinematic model and"
               " on a MuJoCo car, side by side.")


def _mujoco_version() -> str:
    """mujoco's version, read from its package metadata (without importing it)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mujoco")
    except PackageNotFoundError:
        return "not installed"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="carsim", description=DESCRIPTION, epilog=EXIT_HELP,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version",
                   version=f"carsim {__version__} (mujoco {_mujoco_version()})")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in scenarios").set_defaults(fn=_cmd_list)
    r = sub.add_parser("run", help="run a scenario (built-in name or FILE.toml)",
                       epilog=EXIT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scenario", help="scenario name (see 'carsim list') or a .toml file")
    _add_run_options(r)
    r.set_defaults(fn=_cmd_run)
    v = sub.add_parser("validate", help="run scenarios through both plants, check tolerances",
                       epilog=EXIT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    v.add_argument("scenarios", nargs="*", help="names or .toml files (default: all built-in)")
    v.add_argument("--horizon", type=float, help="override every run's length [s]")
    add_set_option(v)
    v.set_defaults(fn=_cmd_validate)
    from carsim.sweep import add_sweep_command  # light: imports nothing heavy until it runs

    add_sweep_command(sub)
    c = sub.add_parser("compare", help="compare report folders: paths, errors, metrics",
                       description="Compare report folders of carsim run (two controllers,"
                                   " two cars, two seeds, ...): one picture of the paths and"
                                   " tracking errors (compare.png), and a table of every"
                                   " metric with its differences from the first report"
                                   " (printed, and written as compare.md and compare.json).")
    c.add_argument("reports", nargs="+", type=Path, metavar="REPORT",
                   help="report folders written by carsim run (at least two)")
    c.add_argument("--out", type=Path,
                   help="folder of compare.png, compare.md and compare.json (default:"
                        " renders/compare/ in the working directory)")
    c.add_argument("--force", action="store_true",
                   help="replace --out even if it is a folder carsim did not write")
    c.add_argument("--picture", action=argparse.BooleanOptionalAction, default=True,
                   help="draw compare.png (default: on)")
    c.set_defaults(fn=_cmd_compare)
    return p


def _guarded(prog: str, fn: Callable[[], int]) -> int:
    """Run ``fn``; a carsim error or Ctrl-C becomes a one-line message and an exit status."""
    try:
        return fn()
    except CarsimError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no partial output was left", file=sys.stderr)
        return EXIT_INTERRUPTED


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``carsim`` console script."""

    def go() -> int:
        args = build_parser().parse_args(argv)
        return args.fn(args)

    return _guarded("carsim", go)


def scenario_main(name: str, argv: Sequence[str] | None = None) -> int:
    """Entry point of ``scenarios/<name>.py``: ``carsim run <name>`` with the same options."""
    p = _Parser(prog=f"scenarios/{name}.py",
                description=f"Run the {name!r} scenario: {get_scenario(name).description}",
                epilog=SCRIPT_EXIT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_run_options(p)

    def run() -> int:
        args = p.parse_args(argv)
        overrides = cli_overrides(args)
        sc = resolve_with_overrides(name, overrides) if overrides else get_scenario(name)
        result = run_and_report(_apply_overrides(sc, args), args)
        # A script shows a scenario (a shortened one fails its checks by design); gating
        # on checks is `carsim run`'s and `carsim validate`'s job.
        return EXIT_RUN_FAILED if result.failure is not None else EXIT_PASSED

    return _guarded(name, run)


if __name__ == "__main__":
    raise SystemExit(main())
