"""The ``carsim`` command line: ``list``, ``run``, ``validate``.

Scenario scripts under ``scenarios/`` call :func:`scenario_main`, which takes the same
options as ``carsim run``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from carsim.console import Progress, ProgressFn, format_table
from carsim.errors import CarsimError
from carsim.experiment import PLANT_CHOICES, RunResult, run_scenario
from carsim.metrics import Check, check_tolerances
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.scenario_file import resolve_scenario

#: Where reports go unless --out says otherwise: renders/<scenario>/ under the repository.
RENDERS = Path(__file__).resolve().parent.parent / "renders"
#: Longest default video [s]; longer runs are sped up to fit.
DEFAULT_VIDEO_SECONDS = 100.0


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


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, help="report folder (default: renders/<scenario>/)")
    p.add_argument("--plant", choices=PLANT_CHOICES, default="both",
                   help="which plants to run (default: both)")
    p.add_argument("--video", action=argparse.BooleanOptionalAction, default=True,
                   help="render the physics run to video.mp4 (default: on)")
    p.add_argument("--seed", type=int, help="seed of the measurement noise")
    p.add_argument("--horizon", type=float, help="override the length of the run [s]")
    p.add_argument("--fps", type=int, default=30, help="video frame rate (default 30)")
    p.add_argument("--speedup", type=float,
                   help=f"video playback speed-up (default: fit in {DEFAULT_VIDEO_SECONDS:g} s)")
    p.add_argument("--camera", choices=("chase", "overview"), default="chase",
                   help="video camera (default: chase)")
    p.add_argument("--size", default="640x480", help="video size WxH (default 640x480)")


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
        sc = sc.with_(horizon=args.horizon)
    return sc


def run_and_report(sc: Scenario, args: argparse.Namespace) -> RunResult:
    """Run a scenario, write its report folder, print the summary."""
    from carsim.report import summary_table, write_report

    out = args.out if args.out is not None else RENDERS / sc.name
    tty = sys.stderr.isatty()
    if args.video and args.plant != "kinematic":
        from carsim.render import check_video_options

        check_video_options(*_parse_size(args.size), args.fps, args.speedup or 1.0, args.camera)
    print(f"carsim: running {sc.name!r} ({sc.description}) through plant(s): {args.plant}")
    result = run_scenario(sc, args.plant, progress=_progress(True))
    video = None
    if args.video and "physics" in result.runs:
        from carsim.physics import build_spec
        from carsim.render import render_video

        width, height = _parse_size(args.size)
        speedup = args.speedup or max(1.0, math.ceil(sc.horizon / DEFAULT_VIDEO_SECONDS))
        ghost = result.runs.get("kinematic-sampled")

        def video(path: Path) -> None:
            info = render_video(result.runs["physics"], path, ghost=ghost, fps=args.fps,
                                speedup=speedup, width=width, height=height,
                                camera=args.camera, progress=tty,
                                spec=build_spec(sc.physics, sc.params))  # the car that ran
            print(f"video: {info.frames} frames at {info.fps} fps, {speedup:g}x speed-up")
    elif args.video:
        print("video: skipped (needs the physics plant; use --plant both or physics)")
    write_report(result, out, video)
    print(summary_table(result))
    print(f"report: {out}")
    return result


def _cmd_list(_: argparse.Namespace) -> int:
    width = max(len(n) for n in SCENARIOS)
    for name in SCENARIOS:
        print(f"{name:<{width}}  {get_scenario(name).description}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    sc = _apply_overrides(resolve_scenario(args.scenario), args)
    result = run_and_report(sc, args)
    failed = [c for c in check_tolerances(sc.name, result.metrics, sc.tolerances)
              if not c.passed and c.metric in result.metrics]
    return 1 if failed else 0


def _format_checks(checks: Sequence[Check]) -> str:
    rows = [("scenario", "metric", "value", "tolerance", "unit", "result")]
    rows += [(c.scenario, c.metric, f"{c.value:.4g}", f"{c.tolerance:g}", c.unit,
              "pass" if c.passed else "FAIL") for c in checks]
    return format_table(rows)


def _cmd_validate(args: argparse.Namespace) -> int:
    from carsim.batch import RunFailure, run_batch

    names = args.scenarios or list(SCENARIOS)
    scenarios = []
    for name in names:
        sc = resolve_scenario(name)
        if args.horizon is not None:
            sc = sc.with_(horizon=args.horizon)
        if not sc.tolerances:
            print(f"{sc.name}: no tolerances set, nothing to check", file=sys.stderr)
            continue
        scenarios.append(sc)
    t0 = time.perf_counter()

    def done(count: int, total: int, sc: Scenario) -> None:
        print(f"{sc.name}: done ({count}/{total}, {time.perf_counter() - t0:.1f} s)",
              file=sys.stderr)

    checks: list[Check] = []
    outcomes = run_batch(scenarios, "both", errors="return", progress=done) if scenarios else []
    for sc, outcome in zip(scenarios, outcomes, strict=True):
        if isinstance(outcome, RunFailure):
            print(f"{sc.name}: run failed: {outcome.error}", file=sys.stderr)
            checks += [Check(sc.name, m, math.nan, tol, "?") for m, tol in sc.tolerances.items()]
        else:
            checks += check_tolerances(sc.name, outcome.metrics, sc.tolerances)
    print(_format_checks(checks))
    failed = [c for c in checks if not c.passed]
    print(f"{len(checks) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="carsim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in scenarios").set_defaults(fn=_cmd_list)
    r = sub.add_parser("run", help="run a scenario (built-in name or FILE.toml)")
    r.add_argument("scenario", help="scenario name (see 'carsim list') or a .toml file")
    _add_run_options(r)
    r.set_defaults(fn=_cmd_run)
    v = sub.add_parser("validate", help="run scenarios through both plants, check tolerances")
    v.add_argument("scenarios", nargs="*", help="names or .toml files (default: all built-in)")
    v.add_argument("--horizon", type=float, help="override every run's length [s]")
    v.set_defaults(fn=_cmd_validate)
    return p


def _guarded(prog: str, fn: Callable[[], int]) -> int:
    """Run ``fn``; a carsim error or Ctrl-C becomes a one-line message and an exit status."""
    try:
        return fn()
    except CarsimError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no partial output was left", file=sys.stderr)
        return 130


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``carsim`` console script."""
    args = build_parser().parse_args(argv)
    return _guarded("carsim", lambda: args.fn(args))


def scenario_main(name: str, argv: Sequence[str] | None = None) -> int:
    """Entry point of ``scenarios/<name>.py``: ``carsim run <name>`` with the same options."""
    p = argparse.ArgumentParser(prog=f"scenarios/{name}.py",
                                description=f"Run the {name!r} scenario: "
                                            f"{get_scenario(name).description}")
    _add_run_options(p)
    args = p.parse_args(argv)

    def run() -> int:
        run_and_report(_apply_overrides(get_scenario(name), args), args)
        return 0

    return _guarded(name, run)


if __name__ == "__main__":
    raise SystemExit(main())
