"""``carsim sweep NAME|FILE``: validate, run (resumably), store, draw and summarise a sweep.

:func:`add_sweep_command` adds the subcommand to ``carsim``'s parser;
``python -m carsim.sweep FILE ...`` runs the same handler on its own.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import hashlib
import itertools
import json
import re
import sqlite3
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from carsim.console import Progress
from carsim.errors import CarsimError, ConfigurationError
from carsim.outputs import RENDERS_DIRNAME, check_report_name, folder_lock
from carsim.overrides import Override, add_set_option, cli_overrides
from carsim.roster import PHYSICS
from carsim.sweep import canon
from carsim.sweep.boundary import Lattice, build_lattice, result_doc, search
from carsim.sweep.builtin import builtin_sweeps, describe, sweep_path
from carsim.sweep.execute import (
    BACKEND_ALIASES,
    BACKENDS,
    LOST,
    check_backend,
    check_ray_address,
    ray_session,
    run_local,
    run_ray,
)
from carsim.sweep.folder import STORE_NAME, claim_sweep_folder, inspect
from carsim.sweep.resolve import check_points, resolve_point
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.runrow import PYTHON_LOOP, run_row, versions
from carsim.sweep.spec import SweepPoint, SweepSpec, load_sweep, parse_sweep, read_toml
from carsim.sweep.store import SweepStore

if TYPE_CHECKING:
    from carsim.batch import BatchPool

#: Folder under ``renders/`` (in the working directory, as run reports) that holds one folder
#: per sweep: renders/sweeps/<name>/, apart from the reports of runs (renders/<scenario>/).
SWEEPS_DIRNAME = "sweeps"
#: Longest horizon of the dry run's calibration run [s] (enough to time the steps).
CALIBRATION_HORIZON = 2.0
#: The note of a run that fell back to the Python loop (carsim.fast.dispatch).
_FALLBACK_NOTE = re.compile(
    r"(?:carsim: )?the (?P<label>.+?) run uses the Python loop: (?P<why>.*)", re.DOTALL)


def flatten_row(spec: SweepSpec, point: SweepPoint, row: dict[str, Any],
                scenario_text: str) -> dict[str, Any]:
    """The stored row of one run: fixed columns, swept parameters, metrics, derived values."""
    row = dict(row)
    row.pop(PYTHON_LOOP, None)  # the banner's, not the store's
    metrics = row.pop("metrics", {}) or {}
    vers = row.pop("versions", None) or versions()
    out: dict[str, Any] = {
        "key": canon.run_key(scenario_text, spec.plant, vers), "idx": point.index,
        "name": point.scenario.name, "plant": spec.plant,
        "carsim_version": vers.get("carsim"), "mujoco_version": vers.get("mujoco"),
        "params_json": canon.dumps(point.coords), "scenario_json": scenario_text,
        "metrics_json": canon.dumps(metrics),
    }
    for k in ("status", "error_class", "error_cause", "error_time", "error_plant",
              "error_message", "failed_checks", "wall_time"):
        out[k] = row.pop(k, None)
    out.update(point.coords)
    out.update(row)
    out.update(metrics)
    return out


def prepare(spec: SweepSpec) -> tuple[list[SweepPoint], list[str], list[str]]:
    """Points, their canonical scenario texts and their keys (this process's versions)."""
    points = sweep_points(spec)
    texts = [canon.scenario_json(p.scenario) for p in points]
    vers = versions()
    keys = [canon.run_key(t, spec.plant, vers) for t in texts]
    return points, texts, keys


def points_digest(spec: SweepSpec) -> str:
    """What the keys of ``spec``'s points are computed from, as one hash.

    The whole sweep (every axis value, the bases, the ``[set]`` table; not its file's
    path), the versions that key a run, and the canonical texts of its first and last points
    (resolved here: a change of carsim's that changes the scenarios changes them too).
    """
    coords = spec.coordinates()
    ends = sorted({0, len(coords) - 1}) if coords else []
    texts = [canon.scenario_json(resolve_point(spec, i, coords[i])) for i in ends]
    doc = {"spec": canon.to_plain(dataclasses.replace(spec, path=None)),
           "versions": versions(), "points": len(coords), "ends": texts}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def cached_keys(spec: SweepSpec, store: SweepStore) -> list[str] | None:
    """The keys of ``spec``'s points as the store remembers them from the last run of this
    very sweep (:meth:`SweepStore.set_point_keys`), or None: no point resolved."""
    if spec.search is not None:
        return None
    return store.point_keys(points_digest(spec))


def definition(spec: SweepSpec) -> dict[str, Any]:
    """What makes a store one sweep's: its name and what decides the meaning of its rows.

    The values of the axes are not in it: a sweep refined or extended (more values, more
    samples) is the same sweep, and its stored points are reused.
    """
    doc = {"name": spec.name, "base": spec.base, "bases": sorted(spec.base_docs),
           "plant": spec.plant, "set": spec.fixed, "axes": spec.axis_keys,
           "scale_horizon": spec.scale_horizon, "converge_tol": spec.converge_tol}
    if spec.scale_gains:  # only when set: definitions stored before the key still match
        doc["scale_gains"] = True
    return json.loads(canon.dumps(doc))


def runs_physics(spec: SweepSpec) -> bool:
    """Whether the sweep's runs include the MuJoCo car."""
    return PHYSICS.name in spec.plants


def all_stored(spec: SweepSpec, out_dir: Path) -> bool:
    """Whether every point of ``spec`` is stored in ``out_dir``'s store, as far as the keys
    it remembers (:func:`cached_keys`) tell: False when unsure."""
    if spec.search is not None:
        return False
    state = inspect(out_dir)
    db = state.path / STORE_NAME
    if state.kind != "sweep" or not db.is_file():
        return False
    try:
        with SweepStore(db, readonly=True) as store:
            keys = cached_keys(spec, store)
            return keys is not None and set(keys) <= store.keys()
    except (CarsimError, sqlite3.DatabaseError, ValueError, KeyError):
        return False


def validate(spec: SweepSpec) -> tuple[list[SweepPoint], list[str], list[str]]:
    """:func:`prepare`, and every point checked to start (:func:`check_points`)."""
    points, texts, keys = prepare(spec)
    check_points(spec, points, runs_physics(spec))
    return points, texts, keys


def estimate_cpu(spec: SweepSpec, points: Sequence[SweepPoint]) -> float:
    """CPU seconds the runs should take, from one short timed run of the first point.

    An upper bound where runs fail early (a singular run stops there). The calibration
    run (after a warm-up) gives the cost of a control step of the ideal plant and of a
    physics step; each run's estimate scales them by its own horizon and rates.
    """
    from carsim.experiment import run_scenario

    sc0 = points[0].scenario
    cal = sc0.with_(horizon=min(sc0.horizon, CALIBRATION_HORIZON))
    with contextlib.suppress(CarsimError):  # warm-up: imports, first model compile, caches
        run_scenario(cal.with_(horizon=min(cal.horizon, 10 * cal.control_period)), spec.plant)
    control_rate = phys_rate = 0.0  # [s] per control period / per physics step
    for name in spec.plants:
        try:
            w = run_scenario(cal, (name,)).wall_time
        except CarsimError:
            continue
        if name == PHYSICS.name:  # its cost follows the physics step, a sweepable key
            phys_rate += sum(w.values()) / (cal.horizon / cal.physics.timestep)
        else:
            control_rate += sum(w.values()) / (cal.horizon / cal.control_period)
    return sum(control_rate * p.scenario.horizon / p.scenario.control_period
               + phys_rate * p.scenario.horizon / p.scenario.physics.timestep for p in points)


def run_sweep(spec: SweepSpec, out_dir: Path, *, backend: str = "processes",
              workers: int | None = None, address: str | None = None,
              stream: TextIO | None = None, progress_mode: str = "auto",
              append: bool = False,
              prepared: tuple[list[SweepPoint], list[str], list[str]] | None = None,
              ) -> dict[str, int]:
    """Run every point of ``spec`` not yet stored in ``out_dir/sweep.sqlite``.

    The store must belong to ``spec``'s definition (:func:`definition`), unless ``append``.
    ``prepared``: :func:`prepare`'s result if the caller has it. The keys of the points are
    remembered in the store (:meth:`SweepStore.set_point_keys`): when every one is stored
    already, a rerun, ``--export`` and the pictures resolve no point.
    Returns counts: ``total``, ``stored`` (before this call), ``ran``, ``failed`` and
    ``lost`` (runs whose worker died or was lost: not stored, so a rerun retries them).
    A boundary sweep (``mode = "boundary"``) runs its proposals round by round
    (:func:`search_boundary`); its counts add ``rounds``.
    """
    stream = stream if stream is not None else sys.stderr
    backend = check_backend(backend)
    with SweepStore(out_dir / STORE_NAME) as store:
        store.check_owner(definition(spec), append=append)
        if store.meta("name") is None:
            if spec.path is not None:
                store.set_meta("sweep_file", spec.path.read_text())
            store.set_meta("name", spec.name)
        if spec.search is not None:
            return search_boundary(spec, store, backend=backend, workers=workers,
                                   address=address, stream=stream,
                                   progress_mode=progress_mode)[0]
        have = store.keys()
        if prepared is None:
            known = cached_keys(spec, store)
            if known is not None and set(known) <= have:
                return {"total": len(known), "stored": len(known), "ran": 0, "failed": 0,
                        "lost": 0}
        points, texts, keys = prepared if prepared is not None else prepare(spec)
        store.set_point_keys(points_digest(spec), keys)
        todo = [i for i, k in enumerate(keys) if k not in have]
        counts = {"total": len(points), "stored": len(points) - len(todo), "ran": 0,
                  "failed": 0, "lost": 0}
        _run_points(spec, store, points, texts, todo, counts, backend=backend,
                    workers=workers, address=address, stream=stream,
                    progress_mode=progress_mode)
    return counts


def _run_points(spec: SweepSpec, store: SweepStore, points: Sequence[SweepPoint],
                texts: Sequence[str], todo: Sequence[int], counts: dict[str, int], *,
                backend: str, workers: int | None, address: str | None, stream: TextIO,
                progress_mode: str, label: str = "",
                pool: BatchPool | None = None) -> dict[int, dict[str, Any]]:
    """Run ``points[i]`` for ``i`` in ``todo`` and store their rows; the rows by ``i``.

    ``counts`` (``ran``, ``failed``, ``lost``) is updated in place; ``pool``: the worker
    processes to run on (processes backend), kept by the caller across calls.
    """
    stored: dict[int, dict[str, Any]] = {}
    if not todo:
        return stored
    run = functools.partial(run_row, plant=spec.plant, converge_tol=spec.converge_tol)
    scs = [points[i].scenario for i in todo]
    bar = Progress(f"sweep {spec.name}{label}", len(todo), "runs", stream=stream,
                   mode=progress_mode)
    it = (run_ray(scs, run, address) if backend == "ray"
          else run_local(scs, run, spec.plant, workers, threads=backend == "threads",
                         pool=pool))
    done = 0
    python_loop: dict[str, int] = {}  # points that ran the Python loop, by reason
    try:
        for j, row in it:
            i = todo[j]
            done += 1
            for why in (row.get(PYTHON_LOOP) or "").splitlines():
                python_loop[why] = python_loop.get(why, 0) + 1
            if row.get("error_cause") == LOST:  # not the run's outcome: rerun next time
                counts["lost"] += 1
                print(f"\n{points[i].scenario.name}: the worker was lost"
                      f" ({row.get('error_message')}); not stored, rerun to retry",
                      file=stream)
                continue
            flat = flatten_row(spec, points[i], row, texts[i])
            store.insert(flat)
            stored[i] = flat
            counts["ran"] += 1
            counts["failed"] += flat["status"] == "failed"
            bar.update(done, f"{counts['failed']} failed")
    finally:
        bar.close()
        close = getattr(it, "close", None)
        if close is not None:
            close()
        for why, n in python_loop.items():
            print(f"sweep {spec.name}{label}: {fallback_line(n, done, why)}", file=stream)
    return stored


def fallback_line(n: int, total: int, note: str) -> str:
    """``"3 of 64 points run the Python loop: <reason> (the physics run)"``, from the note
    of :func:`carsim.fast.dispatch.run_sampled_auto`."""
    found = _FALLBACK_NOTE.fullmatch(note)
    why = f"{found['why']} (the {found['label']} run)" if found else note
    return f"{n} of {total} points run the Python loop: {why}"


def lattice_of(spec: SweepSpec) -> Lattice:
    """The coarse grid of a boundary sweep's searched axes."""
    assert spec.search is not None
    return build_lattice(spec.search, spec.axes)


def group_coords(spec: SweepSpec) -> list[dict[str, Any]]:
    """The combinations of a boundary sweep's other axes (a grid), in run order."""
    assert spec.search is not None
    others = [a for a in spec.axes if a.key not in spec.search.axes]
    return [dict(zip([a.key for a in others], c, strict=True))
            for c in itertools.product(*[a.values or () for a in others])]


def boundary_point(spec: SweepSpec, lattice: Lattice, groups: Sequence[dict[str, Any]],
                   index: int, group: int, pos: tuple[Any, ...]) -> SweepPoint:
    """The sweep point of a boundary search's proposal: the group's values and the searched
    axes' values at ``pos``, in the sweep's axis order."""
    searched = {k: lattice.value(j, p) for j, (k, p) in enumerate(zip(lattice.keys, pos,
                                                                      strict=True))}
    coords = {a.key: searched[a.key] if a.key in searched else groups[group][a.key]
              for a in spec.axes}
    return SweepPoint(index, coords, resolve_point(spec, index, coords))


def search_boundary(spec: SweepSpec, store: SweepStore, *, backend: str = "processes",
                    workers: int | None = None, address: str | None = None,
                    stream: TextIO | None = None, progress_mode: str = "auto",
                    run: bool = True) -> tuple[dict[str, int], dict[str, Any]]:
    """Search the boundary of ``spec`` (``mode = "boundary"``), storing every run.

    Each round's proposals (:func:`carsim.sweep.boundary.plan`) that are not stored yet run
    as an ordinary sweep's points; the search reads the labels of stored ones. The boundary
    is stored in the store's meta (:meth:`SweepStore.set_boundary`). With ``run`` false
    nothing runs: the search replays what is stored (export, pictures). Returns counts as
    :func:`run_sweep`'s, with ``rounds``, and the boundary
    (:func:`carsim.sweep.boundary.result_doc`, with the ``keys`` of its stored points).
    """
    assert spec.search is not None
    stream = stream if stream is not None else sys.stderr
    predicate = spec.search.predicate
    lattice = lattice_of(spec)
    groups = group_coords(spec)
    counts = {"total": 0, "stored": 0, "ran": 0, "failed": 0, "lost": 0, "rounds": 0}
    keys_seen: dict[str, None] = {}  # in proposal order

    def evaluate(batch: list[tuple[int, int, tuple[Any, ...]]]) -> dict[Any, bool]:
        pts = [boundary_point(spec, lattice, groups, i, g, p) for i, g, p in batch]
        texts = [canon.scenario_json(p.scenario) for p in pts]
        vers = versions()
        keys = [canon.run_key(t, spec.plant, vers) for t in texts]
        have = {r["key"]: r for r in store.rows_by_keys(keys)}
        todo = [j for j, k in enumerate(keys) if k not in have]
        counts["stored"] += len(keys) - len(todo)
        counts["rounds"] += 1
        if run:
            ran = _run_points(spec, store, pts, texts, todo, counts, backend=backend,
                              workers=workers, address=address, stream=stream,
                              progress_mode=progress_mode,
                              label=f" (boundary round {counts['rounds']})", pool=pool)
            have.update({keys[j]: row for j, row in ran.items()})
        out = {}
        for (_, g, p), k in zip(batch, keys, strict=True):
            if k in have:
                out[(g, p)] = predicate.inside(have[k])
                keys_seen[k] = None
        return out

    with contextlib.ExitStack() as rounds:  # one pool or Ray session for every round
        pool = None
        if run and backend == "processes" and (workers is None or workers > 1):
            from carsim.batch import BatchPool  # the sweep's points import it anyway

            pool = rounds.enter_context(BatchPool(workers))
        elif run and backend == "ray":
            rounds.enter_context(ray_session(address))
        found = search(lattice, len(groups), evaluate)
    counts["total"] = len(found.order)
    counts["stored"] = counts["total"] - counts["ran"] - counts["lost"]
    doc = result_doc(lattice, found, predicate, groups)
    doc["keys"] = list(keys_seen)
    if run and not store.readonly:
        store.set_boundary(doc)
    return counts, doc


def stored_keys(spec: SweepSpec, store: SweepStore) -> tuple[list[str], dict[str, Any] | None]:
    """The keys of the sweep's stored points, and its boundary (None unless a boundary
    sweep: replayed from the store, nothing run)."""
    if spec.search is None:
        known = cached_keys(spec, store)
        return (known if known is not None else prepare(spec)[2]), None
    _, doc = search_boundary(spec, store, run=False, progress_mode="off")
    return list(doc["keys"]), doc


def default_out(spec: SweepSpec) -> Path:
    """``renders/sweeps/<name>`` under the current working directory."""
    return Path.cwd() / RENDERS_DIRNAME / SWEEPS_DIRNAME / check_report_name(spec.name,
                                                                            "sweep name")


def list_sweeps(out: TextIO) -> int:
    """Print the built-in sweeps, one a line with its description (``carsim sweep --list``)."""
    known = builtin_sweeps()
    width = max((len(n) for n in known), default=0)
    for name, path in known.items():
        print(f"{name:<{width}}  {describe(path)}", file=out)
    return 0


def _dry_run(spec: SweepSpec, out_dir: Path, workers: int | None, out: TextIO) -> int:
    """Validate every point, count what is stored, estimate the CPU time; write nothing."""
    t0 = time.perf_counter()
    state = inspect(out_dir)
    points, _, keys = validate(spec)
    db = state.path / STORE_NAME
    stored = searched = 0
    if state.kind == "sweep" and db.exists():
        with SweepStore(db, readonly=True) as store:
            store.check_owner(definition(spec))
            stored = len(set(keys) & store.keys())
            if spec.search is not None:
                searched = len(stored_keys(spec, store)[0])
    cpu = estimate_cpu(spec, points)
    from carsim.batch import available_cores

    cores = workers or available_cores()
    print(f"sweep {spec.name}: {len(points)} runs ({spec.mode}, axes"
          f" {', '.join(spec.axis_keys)}), {stored} already stored in {db}", file=out)
    if spec.search is not None:
        print("boundary search: those are its coarse grid (with coarse = {...}: the grid it"
              f" picks its points from); it runs the points it needs ({searched} of the"
              " search's points stored so far; the CPU time below is for those counted)",
              file=out)
    if state.kind == "foreign":
        print(f"note: the sweep would be refused: {state.refusal()}", file=out)
    print(f"estimated CPU time {cpu:.0f} s for all runs (~{cpu / cores:.0f} s wall on"
          f" {cores} cores); checked in {time.perf_counter() - t0:.1f} s", file=out)
    return 0


def _export(spec: SweepSpec, out_dir: Path, append: bool, out: TextIO) -> int:
    """Write ``sweep.csv`` from the stored rows of the sweep's points."""
    state = inspect(out_dir)
    db = state.path / STORE_NAME
    if state.kind != "sweep" or not db.is_file():
        raise ConfigurationError(
            f"no sweep store in {state.path} ({state.why or 'nothing stored yet'}); run the"
            " sweep first, or give its folder with --out")
    with folder_lock(state.path), SweepStore(db, readonly=True) as store:
        store.check_owner(definition(spec), append=append)
        keys, _ = stored_keys(spec, store)
        path = state.path / "sweep.csv"
        n = store.export_csv(path, keys)
    print(f"wrote {n} rows to {path}", file=out)
    return 0


def _warn_workers(workers: int | None, backend: str) -> None:
    """Say so when ``--workers`` asks for more runs at a time than this machine has cores."""
    from carsim.batch import available_cores

    cores = available_cores()
    if workers is not None and backend != "ray" and workers > cores:
        print(f"carsim: --workers {workers} is more than the {cores} cores here: the runs share"
              " them (each worker also holds its own memory), so the sweep is no faster and"
              " needs more memory", file=sys.stderr)


@contextlib.contextmanager
def _one_line_errors(out_dir: Path) -> Iterator[None]:
    """The store's and the filesystem's errors as one-line :class:`ConfigurationError`.

    Every row is committed on its own, so the rows stored before such an error are kept and
    a rerun resumes after it.
    """
    try:
        yield
    except sqlite3.DatabaseError as exc:
        raise ConfigurationError(
            f"{out_dir / STORE_NAME}: the sweep store failed ({exc}); the rows stored before"
            " are kept: free space (disk full) and rerun to resume, or, if the file is damaged"
            " or not a sweep store, move it away or choose another --out") from None
    except OSError as exc:
        where = exc.filename if exc.filename is not None else out_dir
        raise ConfigurationError(f"{where}: {exc.strerror or exc}; choose another --out or fix"
                                 " the folder (the rows stored so far are kept)") from None


def load_with_overrides(path: Path, overrides: Sequence[Override]) -> SweepSpec:
    """The sweep file ``path`` with ``--set`` overrides added to its ``[set]`` table.

    An override replaces the file's ``[set]`` value of the same key (written dotted or in a
    table); a swept key cannot be overridden (the sweep's own error says so).
    """
    if not overrides:
        return load_sweep(path)
    doc = read_toml(path, "sweep file")
    table = doc.get("set", {})
    if not isinstance(table, dict):
        return parse_sweep(doc, path)  # the spec's own error for a [set] that is no table
    table = dict(table)
    for o in overrides:
        table.pop(o.key, None)
        head, _, leaf = o.key.partition(".")
        sub = table.get(head)
        if leaf and isinstance(sub, dict):
            table[head] = {k: v for k, v in sub.items() if k != leaf}
        table[o.key] = o.value
    doc["set"] = table
    return parse_sweep(doc, path)


def handle(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """The subcommand's handler; returns the exit status."""
    out = out if out is not None else sys.stdout
    if args.file is not None and not args.list:
        out_dir = Path(args.out) if args.out else Path(RENDERS_DIRNAME)
        with _one_line_errors(out_dir):
            return _handle(args, out)
    return _handle(args, out)


def _handle(args: argparse.Namespace, out: TextIO) -> int:
    if args.list:
        if args.file is not None:
            raise ConfigurationError("--list takes no sweep; give either --list or a sweep")
        return list_sweeps(out)
    if args.file is None:
        raise ConfigurationError("give a sweep: a built-in name (see 'carsim sweep --list')"
                                 " or a sweep file (FILE.toml)")
    spec = load_with_overrides(sweep_path(args.file), cli_overrides(args))
    out_dir = Path(args.out) if args.out else default_out(spec)
    if args.workers is not None and args.workers < 1:
        raise ConfigurationError(f"--workers {args.workers}: must be >= 1")
    if args.address and args.backend != "ray":
        raise ConfigurationError("--address goes with --backend ray")
    if args.dry_run:
        return _dry_run(spec, out_dir, args.workers, out)
    if args.export:
        return _export(spec, out_dir, args.append, out)
    t0 = time.perf_counter()
    # Every point stored already (the keys the store remembers say so): nothing runs, so
    # nothing to check, and no point is resolved.
    prepared = None if all_stored(spec, out_dir) else validate(spec)
    if args.backend == "ray" and args.address:
        check_ray_address(args.address)  # before anything is created
    _warn_workers(args.workers, args.backend)
    with claim_sweep_folder(out_dir, spec.name, force=args.force) as (folder, replaced):
        if replaced is not None:
            print(f"carsim: {replaced.describe()}", file=out)
        db = folder / STORE_NAME
        try:
            counts = run_sweep(spec, folder, backend=args.backend, workers=args.workers,
                               address=args.address, append=args.append,
                               prepared=prepared)
        except KeyboardInterrupt:
            print(f"interrupted: the runs stored so far are kept in {db}; run the same"
                  " command again to resume", file=sys.stderr)
            return 130
        if "rounds" in counts:
            print(f"sweep {spec.name}: boundary search in {counts['rounds']} rounds", file=out)
        print(f"sweep {spec.name}: {counts['total']} runs, {counts['stored']} already stored,"
              f" {counts['ran']} run now ({counts['failed']} failed"
              + (f", {counts['lost']} lost with their worker" if counts["lost"] else "")
              + f") in {time.perf_counter() - t0:.1f} s; database {db}", file=out)
        if args.pictures:
            from carsim.sweep.pictures import draw_all
            from carsim.sweep.summary import write_summary

            with SweepStore(db) as store:
                keys, found = stored_keys(spec, store)
                rows = store.report_rows(keys)
            files = draw_all(spec, rows, folder, found)
            summary = write_summary(spec, rows, folder, files, found)
            print(f"pictures: {', '.join(str(f.name) for f in files)}; summary: {summary}",
                  file=out)
    return 0


def configure_parser(p: argparse.ArgumentParser) -> None:
    """The options of ``carsim sweep``."""
    p.add_argument("file", nargs="?", metavar="SWEEP",
                   help="a built-in sweep's name (see --list) or a sweep file (FILE.toml)")
    p.add_argument("--list", action="store_true",
                   help="list the built-in sweeps with their descriptions")
    p.add_argument("--out", type=Path,
                   help="folder of the database, pictures and summary (default:"
                        " renders/sweeps/<name>/ in the working directory)")
    p.add_argument("--dry-run", action="store_true",
                   help="validate, print the run count and a CPU-time estimate, run nothing")
    p.add_argument("--export", choices=("csv",), help="write the stored table (sweep.csv)")
    p.add_argument("--backend", choices=(*BACKENDS, *BACKEND_ALIASES), default="processes",
                   help="processes: a process pool on this machine (the default; also called"
                        " local), threads over the compiled loop, or ray")
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--workers", type=int,
                   help="runs at a time (processes, threads; default: all cores)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if it is not a sweep folder of carsim's (never the"
                        " working directory, home or root)")
    p.add_argument("--append", action="store_true",
                   help="add the runs to a store of another sweep definition (refused without)")
    p.add_argument("--pictures", action=argparse.BooleanOptionalAction, default=True,
                   help="draw the pictures and summary.md after running (default: on)")
    add_set_option(p, "key of every run ([set] in the sweep file)")


def add_sweep_command(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``sweep`` to ``carsim``'s subcommands; the handler is ``args.func``."""
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep (the validity envelope)",
        description="Run every point of a sweep (a built-in one by name, or a sweep file)"
                    " through the plants, store one row per"
                    " run in an SQLite database (resumable), draw the pictures and write"
                    " summary.md.")
    configure_parser(p)
    p.set_defaults(fn=handle, func=handle)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m carsim.sweep FILE ...``."""
    parser = argparse.ArgumentParser(prog="carsim sweep")
    configure_parser(parser)
    args = parser.parse_args(argv)
    try:
        return handle(args)
    except CarsimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
