"""Cost of a sweep's store, ``--export csv``, pictures and summary as the rows grow.

Rows are synthesised (no simulation), shaped like ``carsim sweep``'s: :func:`run_row`'s
fields and metrics (those of a stored ``both``-plant run), flattened by
:func:`carsim.sweep.command.flatten_row` on a 2-axis sweep of ``lane_change``
(``physics.steer_kp`` x ``physics.drive_kv``, written as ``scale.toml`` next to the store),
with the real points' scenario texts and keys, and the keys remembered in the store as
``carsim sweep`` remembers them. Every measurement is a fresh process; its peak RSS is the
child's ``ru_maxrss``.

* insert: :meth:`SweepStore.insert` per row (one transaction each), as ``_run_points``
  does; the ``flatten_row`` before it and the :func:`~carsim.sweep.command.prepare` of the
  points (resolving every one) are timed apart (their own columns);
* export: :meth:`SweepStore.export_csv` of every stored key;
* pictures: :meth:`SweepStore.report_rows` + :func:`draw_all` + :func:`write_summary`;
* cli export: ``python -m carsim.sweep scale.toml --out FOLDER --export csv``, start-up
  included (the real command: the keys it exports are those the store remembers);
* cli rerun: ``python -m carsim.sweep scale.toml --out FOLDER --backend threads``: every
  point stored, so nothing runs; the pictures and ``summary.md`` are drawn;
* prepare: resolving ``--prepare`` points (what a sweep pays before its first run).

``s`` is wall clock, ``CPU s`` the CPU time of the step (insert: of the inserts alone; the
cli rows: the whole process, start-up included): on a shared machine the
wall clock stretches with the load (printed), the CPU time much less.

Then the per-run overhead of ``carsim sweep``'s scheduler, store and progress
(``_run_points``, its ``run_row`` replaced by :func:`canned_row`) from 16 to 10 000 runs,
on processes and threads with 2 workers (points prepared before the clock starts).

    PYTHONPATH=$PWD python benchmarks/sweep_scale.py [--rows 16 1000 10000 100000]
        [--prepare 10000] [--runs 16 100 1000 10000] [--backends processes threads]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, random, resource, sys, time
from pathlib import Path
from carsim.sweep.command import flatten_row, prepare
from carsim.sweep.runrow import versions
from carsim.sweep.spec import parse_sweep
from carsim.sweep.store import SweepStore

what, n, folder = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])
side = max(1, round(n ** 0.5))
other = -(-n // side)
TOML = "\n".join([
    'name = "scale"', 'base = "lane_change"', 'plant = "both"',
    'metrics = ["physics_steady_error", "max_trajectory_distance"]', "[axes]",
    f'"physics.steer_kp" = {{logspace = [3.0, 3000.0, {side}]}}',
    f'"physics.drive_kv" = {{logspace = [1.0, 300.0, {other}]}}', ""])
doc = {"name": "scale", "base": "lane_change", "plant": "both",
       "metrics": ["physics_steady_error", "max_trajectory_distance"],
       "axes": {"physics.steer_kp": {"logspace": [3.0, 3000.0, side]},
                "physics.drive_kv": {"logspace": [1.0, 300.0, other]}}}
spec = parse_sweep(doc)
METRICS = [m + s for m in ("continuous", "kinematic", "physics")
           for s in ("_rms_error", "_max_error", "_final_error", "_steady_error")] + [
    "sampling_max_distance", "sampling_final_distance", "lateral_slip_rms",
    "lateral_slip_max", "steering_error_rms", "steering_error_max", "steering_max_abs",
    "speed_error_rms", "speed_error_max", "max_error_difference", "max_trajectory_distance",
    "final_trajectory_distance", "max_heading_difference", "creep_pred_max",
    "creep_pred_rms", "car_lat_accel_max", "slip_ratio"]
VERS = versions()  # as prepare keys the points
t0, c0 = time.perf_counter(), time.process_time()
if what == "prepare":
    prepare(spec)
elif what == "insert":
    from carsim.sweep.command import definition, points_digest
    from carsim.sweep.folder import claim_sweep_folder
    points, texts, keys = prepare(spec)
    prep = time.perf_counter() - t0
    rnd = random.Random(0)
    spent = flatten = cpu = 0.0
    with claim_sweep_folder(folder, spec.name) as (out, _), \
            SweepStore(out / "sweep.sqlite") as store:
        (out / "scale.toml").write_text(TOML)
        store.check_owner(definition(spec))
        store.set_meta("name", spec.name)
        store.set_point_keys(points_digest(spec), keys)
        for i, point in enumerate(points):
            failed = rnd.random() < 0.02
            row = {"status": "failed" if failed else "ok",
                   "error_class": "SimulationError" if failed else None,
                   "error_cause": "diverged" if failed else None,
                   "error_time": 3.2 if failed else None,
                   "error_plant": "physics" if failed else None,
                   "error_message": "state not finite" if failed else None,
                   "failed_checks": None, "wall_time": rnd.uniform(0.3, 0.6),
                   "outcome_continuous": "converged", "outcome_kinematic": "converged",
                   "outcome_physics": "sim_failure" if failed else "converged",
                   "ref_speed_max": 1.29, "ref_lat_accel_max": 0.33,
                   "ay_over_mu_g": 0.033, "mu": 1.0, "tau_c": 0.002,
                   "physics_steps": 40000, "cpu_time": rnd.uniform(0.3, 0.6),
                   "metrics": {m: rnd.lognormvariate(-7, 2) for m in METRICS},
                   "versions": VERS}
            t1 = time.perf_counter()
            flat = flatten_row(spec, point, row, texts[i])
            t2, c2 = time.perf_counter(), time.process_time()
            store.insert(flat)
            t3 = time.perf_counter()
            flatten += t2 - t1
            spent += t3 - t2
            cpu += time.process_time() - c2
elif what == "export":
    with SweepStore(folder / "sweep.sqlite", readonly=True) as store:
        store.export_csv(folder / "sweep.csv", sorted(store.keys()))
elif what == "pictures":
    from carsim.sweep.pictures import draw_all
    from carsim.sweep.summary import write_summary
    with SweepStore(folder / "sweep.sqlite", readonly=True) as store:
        rows = store.report_rows(store.keys())
    files = draw_all(spec, rows, folder)
    write_summary(spec, rows, folder, files)
if what != "insert":
    spent, flatten, prep = time.perf_counter() - t0, 0.0, 0.0
    cpu = time.process_time() - c0
print(json.dumps({"s": spent, "flatten": flatten, "prepare": prep, "cpu": cpu,
                  "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


OVERHEAD = r"""
import json, resource, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[4])
import sweep_scale
from carsim.sweep import command
from carsim.sweep.spec import parse_sweep
from carsim.sweep.store import SweepStore

n, folder, backend = int(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
side = max(1, round(n ** 0.5))
spec = parse_sweep({"name": "overhead", "base": "lane_change", "plant": "both", "axes": {
    "physics.steer_kp": {"logspace": [3.0, 3000.0, side]},
    "physics.drive_kv": {"logspace": [1.0, 300.0, -(-n // side)]}}})
points, texts, keys = command.prepare(spec)
command.run_row = sweep_scale.canned_row
counts = {"ran": 0, "failed": 0, "lost": 0}
t0 = time.perf_counter()
with open("/dev/null", "w") as sink, SweepStore(folder / "sweep.sqlite") as store:
    command._run_points(spec, store, points, texts, range(len(points)), counts,
                        backend=backend, workers=2, address=None, stream=sink,
                        progress_mode="auto")
print(json.dumps({"s": time.perf_counter() - t0, "runs": counts["ran"],
                  "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def canned_row(sc: object, plant: str, converge_tol: float) -> dict[str, object]:
    """A run that does nothing: the row of a converged ``both`` run (the overhead probe)."""
    return {"status": "ok", "error_class": None, "error_cause": None, "error_time": None,
            "error_plant": None, "error_message": None, "failed_checks": None,
            "outcome_continuous": "converged", "outcome_kinematic": "converged",
            "outcome_physics": "converged", "ref_speed_max": 1.29, "ay_over_mu_g": 0.033,
            "mu": 1.0, "tau_c": 0.002, "physics_steps": 40000, "cpu_time": 0.0,
            "metrics": {"max_trajectory_distance": 4.7e-4, "physics_steady_error": 1.9e-4},
            "versions": {"carsim": "0.1.0", "mujoco": "4.1.0"}, "wall_time": 0.0}


def overhead(n: int, folder: Path, backend: str) -> tuple[float, int, float]:
    """(seconds, runs stored, peak RSS [MB]) of ``_run_points`` over ``n`` canned runs."""
    out = subprocess.run([sys.executable, "-c", OVERHEAD, str(n), str(folder), backend,
                          str(Path(__file__).resolve().parent)],
                         check=True, capture_output=True, text=True).stdout
    doc = json.loads(out.strip().splitlines()[-1])
    return doc["s"], doc["runs"], doc["rss"] / 1e6


def measure(what: str, n: int, folder: Path) -> tuple[float, float, float, float, float]:
    """(seconds, seconds of flatten_row, seconds of prepare, peak RSS [MB], CPU seconds) of
    one measurement in a fresh process (flatten and prepare only for ``insert``; not in its
    seconds; its CPU seconds are the whole child's)."""
    proc = subprocess.run([sys.executable, "-c", CHILD, what, str(n), str(folder)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{what} {n} failed:\n{proc.stderr}")
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    return doc["s"], doc["flatten"], doc["prepare"], doc["rss"] / 1e6, doc["cpu"]


def cli(args: list[str], folder: Path) -> tuple[float, float, float]:
    """(wall seconds, peak RSS [MB], CPU seconds) of ``python -m carsim.sweep scale.toml
    --out folder ARGS`` (start-up included)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "carsim.sweep", str(folder / "scale.toml"),
                             "--out", str(folder), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    assert proc.stderr is not None
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if status != 0:
        raise SystemExit(f"carsim sweep {' '.join(args)} failed: {err}")
    return seconds, usage.ru_maxrss * 1024 / 1e6, usage.ru_utime + usage.ru_stime


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, nargs="+", default=[16, 1000, 10000, 100000],
                   help="store sizes; export and pictures at the largest")
    p.add_argument("--prepare", type=int, default=10000,
                   help="points for the prepare measurement (0: skip)")
    p.add_argument("--runs", type=int, nargs="*", default=[16, 100, 1000, 10000],
                   help="runs of the per-run overhead table (none: skip it)")
    p.add_argument("--backends", nargs="+", default=["processes", "threads"],
                   choices=("processes", "threads"), help="backends of the overhead table")
    args = p.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} at the start (wall"
          " seconds stretch with the load; the CPU seconds less so)")
    print(f"{'step':<12} {'rows':>8} {'s':>8} {'CPU s':>8} {'ms/row':>8} {'peak RSS [MB]':>14}"
          f" {'flatten_row s':>14} {'prepare s':>10}")

    def line(what: str, n: int, s: float, cpu: float, rss: float, extra: str = "") -> None:
        print(f"{what:<12} {n:>8} {s:>8.2f} {cpu:>8.2f} {1e3 * s / n:>8.3f} {rss:>14.0f}{extra}",
              flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        for n in args.rows:
            folder = Path(tmp) / str(n)
            s, flat, prep, rss, cpu = measure("insert", n, folder)
            line("insert", n, s, cpu, rss, f" {flat:>14.2f} {prep:>10.2f}")
        n = max(args.rows)
        folder = Path(tmp) / str(n)
        for what in ("export", "pictures"):
            s, _, _, rss, cpu = measure(what, n, folder)
            line(what, n, s, cpu, rss)
        for what, cli_args in (("cli export", ["--export", "csv"]),
                               ("cli rerun", ["--backend", "threads"])):
            s, rss, cpu = cli(cli_args, folder)
            line(what, n, s, cpu, rss)
        print(f"load {os.getloadavg()[0]:.1f} at the end", flush=True)
        if args.prepare:
            s, _, _, rss, cpu = measure("prepare", args.prepare, Path(tmp))
            line("prepare", args.prepare, s, cpu, rss)
        if args.runs:
            print("\nper-run overhead: carsim.sweep.command._run_points (scheduler, store,"
                  " progress) over a run that returns a canned row, 2 workers")
            print(f"{'backend':<10} {'runs':>8} {'s':>8} {'ms/run':>8} {'peak RSS [MB]':>14}")
            for backend in args.backends:
                for n in args.runs:
                    folder = Path(tmp) / f"{backend}{n}"
                    folder.mkdir()
                    s, ran, rss = overhead(n, folder, backend)
                    print(f"{backend:<10} {ran:>8} {s:>8.2f} {1e3 * s / ran:>8.3f}"
                          f" {rss:>14.0f}", flush=True)


if __name__ == "__main__":
    main()
