"""Boundary sweeps end to end on a tiny real sweep: killed and resumed, and on every backend,
the same rows and the same boundary."""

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

from carsim.sweep.command import main, run_sweep
from carsim.sweep.spec import load_sweep
from carsim.sweep.store import SweepStore

ROOT = Path(__file__).resolve().parent.parent

#: The heading at which the kinematic parking from three start positions hits its steering
#: limit within 2 s (inside: the run ends, not converged, without a singular controller).
TINY = """
name = "tiny_boundary"
base = "parking"
plant = "kinematic"
mode = "boundary"
predicate = {outcome = "kinematic", equals = "not_converged"}
[set]
horizon = 2.0
[start_poses]
x = [0.5, 1.0, 1.5]
theta = [0.0, 0.4]
[boundary]
axes = ["initial.theta"]
resolution = {"initial.theta" = 0.05}
"""
#: Runs of TINY: per start x, 2 coarse runs and 3 halvings of 0.4 rad down to 0.05 rad.
TINY_RUNS = 3 * (2 + 3)
#: TINY on the grid its bisection reaches (9 headings 0.05 rad apart), warm-started: the
#: first start x from the two ends, the others from its crossing.
TINY_WARM = TINY.replace("theta = [0.0, 0.4]", "theta = {linspace = [0.0, 0.4, 9]}").replace(
    'resolution = {"initial.theta" = 0.05}', 'coarse = {"initial.theta" = 8}\nwarm_start = true')
#: Rows of a sweep stored before the kill: past the first combination's coarse grid.
KILL_AFTER = {TINY: 7, TINY_WARM: 6}






def boundary(db: Path) -> dict:
    with SweepStore(db) as st:
        doc = st.boundary()
    assert doc is not None
    return doc


def _env(*extra: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, extra), str(ROOT)])}


#: Each stored row held this long [s] in the sweep the test kills, so that the kill lands
#: inside the search whatever the machine's speed (the tiny runs take milliseconds).
ROW_DELAY = 0.2
#: A sitecustomize for that sweep's processes: the driver (the one writer of the store)
#: sleeps after each insert; nothing else changes.
SLOW_STORE = f"""
import time
from carsim.sweep.store import SweepStore
_insert = SweepStore.insert
def insert(self, row):
    stored = _insert(self, row)
    time.sleep({ROW_DELAY})
    return stored
SweepStore.insert = insert
"""


@pytest.mark.slow
def test_a_boundary_sweep_finds_the_singular_heading_and_draws_it(tmp_path):
    f = write(tmp_path / "tiny.toml", TINY)
    out = tmp_path / "o"
    assert main([str(f), "--out", str(out), "--workers", "2"]) == 0
    rows = table(out / "sweep.sqlite")
    assert len(rows) == len({r["key"] for r in rows}) == TINY_RUNS
    doc = boundary(out / "sweep.sqlite")
    assert doc["complete"] and len(doc["groups"]) == 3
    for g in doc["groups"]:
        (cell,) = g["cells"]
        lo, hi = cell["initial.theta"]
        assert hi - lo <= 0.05 + 1e-12
        inside = [r for r in rows if r["initial.x"] == g["coords"]["initial.x"]
                  and r["initial.theta"] <= lo]
        assert all(r["outcome_kinematic"] == "not_converged" for r in inside)
    text = (out / "summary.md").read_text()
    assert "## Boundary" in text and "to the resolution `initial.theta` 0.05" in text
    assert (out / "boundary.png").stat().st_size > 10_000
    assert main([str(f), "--out", str(out), "--export", "csv"]) == 0
    assert len((out / "sweep.csv").read_text().splitlines()) == 1 + TINY_RUNS


@pytest.mark.slow
def test_the_warm_start_finds_the_cold_searchs_crossings_with_fewer_runs(tmp_path):
    cold, warm = tmp_path / "cold", tmp_path / "warm"
    run_sweep(load_sweep(write(tmp_path / "cold.toml", TINY)), cold, workers=2,
              progress_mode="off")
    run_sweep(load_sweep(write(tmp_path / "warm.toml", TINY_WARM)), warm, workers=2,
              progress_mode="off")
    found = [[(g["coords"], [pytest.approx(v) for v in c["initial.theta"]], c["inside"])
              for c in g["cells"]] for g in boundary(cold / "sweep.sqlite")["groups"]]
    assert [[(g["coords"], c["initial.theta"], c["inside"]) for c in g["cells"]]
            for g in boundary(warm / "sweep.sqlite")["groups"]] == found
    assert len(table(warm / "sweep.sqlite")) < TINY_RUNS


@pytest.mark.slow
@pytest.mark.parametrize("text", [TINY, TINY_WARM], ids=["cold", "warm"])
def test_a_boundary_sweep_killed_mid_search_resumes_to_the_same_boundary(tmp_path, text):
    f = write(tmp_path / "tiny.toml", text)
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "carsim.sweep", str(f), "--out", str(killed),
           "--workers", "2", "--no-pictures"]
    slow = tmp_path / "slow"
    slow.mkdir()
    write(slow / "sitecustomize.py", SLOW_STORE)
    proc = subprocess.Popen(cmd, env=_env(slow), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = killed / "sweep.sqlite"
    deadline = time.monotonic() + SUBPROCESS_TIMEOUT
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                try:
                    stored = sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:
                    stored = 0
                if stored >= KILL_AFTER[text]:  # past the coarse grid, inside the search
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=SUBPROCESS_TIMEOUT)
    partial = table(db)
    assert KILL_AFTER[text] <= len(partial)
    subprocess.run(cmd, env=_env(), check=True, timeout=SUBPROCESS_TIMEOUT, capture_output=True)
    resumed = table(db)
    fresh_dir = tmp_path / "fresh"
    run_sweep(load_sweep(f), fresh_dir, workers=1, progress_mode="off")
    fresh = table(fresh_dir / "sweep.sqlite")
    assert len(partial) < len(resumed) == len({r["key"] for r in resumed})
    assert text != TINY or len(resumed) == TINY_RUNS
    assert {r["key"]: r for r in partial}.items() <= {r["key"]: r for r in resumed}.items()
    assert resumed == fresh
    assert boundary(db) == boundary(fresh_dir / "sweep.sqlite")


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["threads", "ray"])
@pytest.mark.parametrize("text", [TINY, TINY_WARM], ids=["cold", "warm"])
def test_a_boundary_sweep_is_bit_identical_on_every_backend(tmp_path, backend, text):
    if backend == "ray":
        pytest.importorskip("ray", reason="the Ray backend needs the ray extra (carsim[ray])")
    spec = load_sweep(write(tmp_path / "tiny.toml", text))
    run_sweep(spec, tmp_path / "local", workers=2, progress_mode="off")
    run_sweep(spec, tmp_path / backend, backend=backend, workers=None if backend == "ray"
              else 2, progress_mode="off")
    local = table(tmp_path / "local" / "sweep.sqlite")
    assert (len(local) == TINY_RUNS) if text == TINY else len(local) > 0
    assert table(tmp_path / backend / "sweep.sqlite") == local
    assert boundary(tmp_path / backend / "sweep.sqlite") == boundary(
        tmp_path / "local" / "sweep.sqlite")
