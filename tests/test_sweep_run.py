"""Sweep runs end to end: rows, failures as rows, resumption, pictures, backends."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sweep_helpers import SUBPROCESS_TIMEOUT, table, write

from carsim.kinematics import CarState
from carsim.scenario import get_scenario
from carsim.sweep.command import main, run_sweep
from carsim.sweep.runrow import run_row
from carsim.sweep.spec import load_sweep
from carsim.sweep.store import SweepStore

ROOT = Path(__file__).resolve().parent.parent






def test_a_singular_run_is_stored_as_a_failed_row():
    sc = get_scenario("parking").with_(initial=CarState(1.0, 10.0, 0.3, 0.0), horizon=3.0)
    row = run_row(sc, "kinematic")
    assert row["status"] == "failed"
    assert row["error_class"] == "ControllerSingularityError"
    assert row["error_cause"] == "steering_limit"
    assert row["error_plant"] == "kinematic-continuous"
    assert 0.0 < row["error_time"] < 3.0
    assert row["outcome_kinematic"] == "singular"
    ok = run_row(sc.with_(initial=CarState(1.0, 10.0, 0.0, 0.0)), "kinematic")
    assert ok["status"] in ("ok", "check_failed") and ok["outcome_kinematic"] == "not_converged"
    assert ok["metrics"]["kinematic_final_goal_distance"] > 0.01  # 3 s is far from parked


@pytest.mark.slow
def test_start_pose_sweep_stores_rows_and_draws_the_region_of_attraction(tmp_path):
    f = write(tmp_path / "roa.toml", """
base = "parking"
plant = "kinematic"
[set]
horizon = 2.0
[start_poses]
x = [0.5, 1.5]
y = [9.5, 10.5]
theta = [0.0, 0.4]
""")
    assert main([str(f), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    rows = table(tmp_path / "o" / "sweep.sqlite")
    assert len(rows) == 8 and len({r["key"] for r in rows}) == 8
    assert {r["status"] for r in rows if r["initial.theta"] == 0.4} == {"failed"}
    assert (tmp_path / "o" / "roa.png").stat().st_size > 10_000
    text = (tmp_path / "o" / "summary.md").read_text()
    assert "converges (final goal distance < 0.01 m) from 0 of 8 start poses" in text
    assert "ControllerSingularityError (steering_limit)" in text


@pytest.mark.slow
def test_one_and_two_axis_sweeps_draw_their_pictures(tmp_path):
    one = write(tmp_path / "one.toml", """
base = "lane_change"
[set]
horizon = 2.0
[axes]
"physics.latency" = [0.0, 0.01, 0.02]
""")
    two = write(tmp_path / "two.toml", """
base = "lane_change"
[set]
horizon = 2.0
[axes]
"physics.latency" = [0.0, 0.02]
"physics.noise_std" = {values = [0.0, 0.01], vector = [1, 1, 1, 0]}
""")
    assert main([str(one), "--out", str(tmp_path / "o1"), "--workers", "1"]) == 0
    assert main([str(two), "--out", str(tmp_path / "o2"), "--workers", "1"]) == 0
    assert (tmp_path / "o1" / "sweep_1d.png").stat().st_size > 10_000
    assert (tmp_path / "o2" / "sweep_2d.png").stat().st_size > 10_000
    assert "Max distance, MuJoCo car vs ideal model" in (tmp_path / "o2" / "summary.md").read_text()
    assert main([str(two), "--out", str(tmp_path / "o2"), "--export", "csv"]) == 0
    assert len((tmp_path / "o2" / "sweep.csv").read_text().splitlines()) == 1 + 4


def test_dry_run_counts_runs_and_estimates_cpu_time(tmp_path, capsys):
    f = write(tmp_path / "dry.toml", """
base = "lane_change"
plant = "kinematic"
[set]
horizon = 0.5
[axes]
u1 = {linspace = [0.5, 1.0, 3]}
"physics.seed" = [1, 2]
""")
    assert main([str(f), "--out", str(tmp_path / "o"), "--dry-run", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "sweep dry: 6 runs (grid, axes u1, physics.seed), 0 already stored" in out
    assert "estimated CPU time" in out
    assert not (tmp_path / "o" / "sweep.sqlite").exists()


def test_bad_sweep_file_is_an_error_before_anything_runs(tmp_path, capsys):
    f = write(tmp_path / "bad.toml", 'base = "lane_change"\n[axes]\nphysics.colour = [1, 2]\n')
    assert main([str(f), "--out", str(tmp_path / "o")]) == 2
    assert "unknown key 'colour'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


RESUME = """
base = "lane_change"
[set]
horizon = 2.0
[axes]
"physics.latency" = {linspace = [0.0, 0.03, 16]}
u1 = [0.6, 0.8]
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.mark.slow
def test_a_sweep_killed_mid_run_resumes_without_duplicates_or_losses(tmp_path):
    f = write(tmp_path / "resume.toml", RESUME)
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "carsim.sweep", str(f), "--out", str(killed),
           "--workers", "2", "--no-pictures"]
    proc = subprocess.Popen(cmd, env=_env(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = killed / "sweep.sqlite"
    deadline = time.monotonic() + SUBPROCESS_TIMEOUT
    stored = 0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                try:
                    stored = sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:
                    stored = 0
                if stored >= 4:
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, mid-sweep
    finally:
        proc.wait(timeout=SUBPROCESS_TIMEOUT)
    partial = table(db)
    assert 4 <= len(partial) < 32
    subprocess.run(cmd, env=_env(), check=True, timeout=SUBPROCESS_TIMEOUT,
                   capture_output=True)
    resumed = table(db)
    fresh_dir = tmp_path / "fresh"
    run_sweep(load_sweep(f), fresh_dir, workers=1, progress_mode="off")
    fresh = table(fresh_dir / "sweep.sqlite")
    assert len(resumed) == len({r["key"] for r in resumed}) == 32
    assert {r["key"]: r for r in partial}.items() <= {r["key"]: r for r in resumed}.items()
    assert resumed == fresh


@pytest.mark.slow
def test_ray_and_local_rows_are_bit_identical(tmp_path):
    pytest.importorskip("ray", reason="the Ray backend needs the ray extra (carsim[ray])")
    f = write(tmp_path / "ray.toml", """
base = "lane_change"
[set]
horizon = 2.0
[axes]
"physics.latency" = [0.0, 0.02]
"physics.noise_std" = {values = [0.0, 0.01], vector = [1, 1, 1, 0]}
""")
    spec = load_sweep(f)
    run_sweep(spec, tmp_path / "local", workers=2, progress_mode="off")
    run_sweep(spec, tmp_path / "ray", backend="ray", progress_mode="off")
    local = table(tmp_path / "local" / "sweep.sqlite")
    ray = table(tmp_path / "ray" / "sweep.sqlite")
    assert len(local) == 4
    assert local == ray


@pytest.mark.slow
def test_threads_and_local_rows_are_bit_identical(tmp_path):
    f = write(tmp_path / "threads.toml", """
base = "lane_change"
plant = "physics"
[set]
horizon = 2.0
[axes]
"physics.latency" = [0.0, 0.02]
"physics.friction" = [0.5, 1.0]
""")
    spec = load_sweep(f)
    run_sweep(spec, tmp_path / "local", workers=2, progress_mode="off")
    run_sweep(spec, tmp_path / "threads", backend="threads", workers=2, progress_mode="off")
    local = table(tmp_path / "local" / "sweep.sqlite")
    assert len(local) == 4
    assert local == table(tmp_path / "threads" / "sweep.sqlite")


def test_the_subcommand_plugs_into_a_parser(tmp_path, capsys):
    import argparse

    from carsim.sweep import add_sweep_command

    parser = argparse.ArgumentParser(prog="carsim")
    add_sweep_command(parser.add_subparsers(dest="command", required=True))
    f = write(tmp_path / "p.toml", 'base = "lane_change"\nplant = "kinematic"\n'
              '[set]\nhorizon = 0.2\n[axes]\nu1 = [0.5, 0.7]\n')
    args = parser.parse_args(["sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                              "--no-pictures"])
    assert args.fn(args) == 0
    assert "2 runs, 0 already stored, 2 run now (0 failed)" in capsys.readouterr().out


def _dies_in_a_worker(sc):
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        os._exit(1)  # a native crash, as far as the pool can tell
    return {"status": "ok", "metrics": {}, "u1": sc.u1}


@pytest.mark.slow
def test_runs_whose_worker_dies_come_back_lost_and_the_rest_still_run():
    from carsim.sweep.execute import LOST, run_local

    base = get_scenario("lane_change").with_(horizon=0.1)
    scs = [base.with_(u1=0.5 + 0.01 * i) for i in range(8)]
    out = dict(run_local(scs, _dies_in_a_worker, "kinematic", workers=2))
    assert sorted(out) == list(range(8))
    lost = [i for i, r in out.items() if r.get("error_cause") == LOST]
    assert lost and all(out[i]["status"] == "failed" for i in lost)
    assert all(out[i]["u1"] == scs[i].u1 for i in out if i not in lost)


def test_a_check_on_a_metric_the_plants_do_not_report_is_skipped_not_failed():
    sc = get_scenario("lane_change").with_(horizon=2.0)
    assert any(name.startswith("physics_") for name in sc.tolerances)
    row = run_row(sc, "kinematic")
    failed = (row["failed_checks"] or "").split(",")
    assert not any(name.startswith("physics_") or name == "max_trajectory_distance"
                   for name in failed)


@pytest.mark.slow
def test_a_stored_sweep_reruns_exports_and_draws_without_resolving_a_point(tmp_path,
                                                                           monkeypatch):
    from carsim.sweep import command

    f = write(tmp_path / "s.toml", """
base = "lane_change"
plant = "kinematic"
[set]
horizon = 1.0
[axes]
"u1" = [0.4, 0.5, 0.6]
""")
    out = tmp_path / "o"
    assert main([str(f), "--out", str(out), "--workers", "1", "--no-pictures"]) == 0
    resolved: list[int] = []
    real = command.resolve_point
    monkeypatch.setattr(command, "resolve_point",
                        lambda spec, i, coords: resolved.append(i) or real(spec, i, coords))
    monkeypatch.setattr(command, "prepare", lambda spec: pytest.fail("resolved every point"))
    assert main([str(f), "--out", str(out), "--workers", "1"]) == 0
    assert main([str(f), "--out", str(out), "--export", "csv"]) == 0
    assert set(resolved) == {0, 2}  # the first and last, for the digest of the sweep
    assert len((out / "sweep.csv").read_text().splitlines()) == 1 + 3
    assert (out / "summary.md").is_file()
    monkeypatch.undo()
    g = write(tmp_path / "s.toml", f.read_text().replace("0.6]", "0.6, 0.7]"))
    assert main([str(g), "--out", str(out), "--workers", "1", "--no-pictures"]) == 0
    with SweepStore(out / "sweep.sqlite") as st:
        assert len(st.keys()) == 4  # another sweep's digest: its points resolved and run


@pytest.mark.slow
def test_the_banner_counts_the_points_that_fall_back_to_the_python_loop(tmp_path, capsys):
    f = write(tmp_path / "fb.toml", """
base = "lane_change"
plant = "kinematic"
[set]
horizon = 0.5
"controller.kind" = "pure_pursuit"
[axes]
u1 = [0.4, 0.5]
""")
    assert main([str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--no-pictures"]) == 0
    err = capsys.readouterr().err
    assert ("2 of 2 points run the Python loop: the controller PurePursuit is written in"
            " Python") in err and "(the kinematic-sampled run)" in err
    assert "uses the Python loop" not in err  # said once, in the banner, not per run
    with SweepStore(tmp_path / "o" / "sweep.sqlite") as st:
        assert "python_loop" not in st.columns()


@pytest.mark.slow
def test_a_compiled_sweep_says_nothing_of_the_python_loop(tmp_path, capsys):
    f = write(tmp_path / "c.toml", """
base = "lane_change"
plant = "kinematic"
[set]
horizon = 0.5
[axes]
u1 = [0.4, 0.5]
""")
    assert main([str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--no-pictures"]) == 0
    assert "Python loop" not in capsys.readouterr().err
