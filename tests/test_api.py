"""The public Python API (``import carsim``): its names, no side effect on import, and that
each function gives what the machinery under it gives."""

from __future__ import annotations

import ast
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import carsim
from carsim.errors import ConfigurationError
from carsim.experiment import RunResult, run_scenario
from carsim.scenario import SCENARIOS, get_scenario
from carsim.sweep.spec import parse_sweep

ROOT = Path(__file__).resolve().parent.parent
#: Short enough for the quick tier, long enough for every metric to be defined [s].
SHORT_HORIZON = 2.0


def _fresh(code: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter that imports this checkout's carsim."""
    base = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    full = dict(base, PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=full, cwd=ROOT, timeout=120)


def test_import_carsim_changes_no_environment_and_imports_no_mujoco() -> None:
    proc = _fresh(
        "import json, os, sys\n"
        "before = dict(os.environ)\n"
        "import carsim\n"
        "print(json.dumps({'env_same': dict(os.environ) == before,"
        " 'mujoco': 'mujoco' in sys.modules, 'numpy': 'numpy' in sys.modules,"
        " 'gl': os.environ.get('MUJOCO_GL')}))\n")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"env_same": True, "mujoco": False, "numpy": False,
                                       "gl": None}


def test_every_public_name_resolves_and_is_documented() -> None:
    assert "run" in carsim.__all__ and "load_scenario" in carsim.__all__
    for name in carsim.__all__:
        value = getattr(carsim, name)
        if name != "__version__":
            assert (value.__doc__ or "").strip(), f"carsim.{name} has no docstring"
    assert set(carsim.__all__) <= set(dir(carsim))
    # the package's lazy list is written out (import carsim stays cheap): it must be the API's
    api = importlib.import_module("carsim.api")
    assert set(carsim.__all__) == {*api.__all__, "__version__"}
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        carsim.nonexistent  # noqa: B018

@pytest.mark.slow

def test_carsim_asks_for_egl_when_it_first_imports_mujoco() -> None:
    # A physics module imports mujoco before anything renders: the default must be set then.
    proc = _fresh("import os, carsim.physics.plant\n"
                  "from carsim.render.gl import gl_backend\n"
                  "print(os.environ['MUJOCO_GL'], gl_backend())\n")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["egl", "egl"]


def test_a_backend_the_user_chose_is_kept() -> None:
    proc = _fresh("import os, carsim.physics.plant\nprint(os.environ['MUJOCO_GL'])\n",
                  env={"MUJOCO_GL": "disable"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "disable"


def _mujoco_imports(path: Path) -> list[tuple[int, str, bool]]:
    """(line, imported module, at module level) of every import of mujoco in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    type_checking = [n for n in ast.walk(tree) if isinstance(n, ast.If)
                     and isinstance(n.test, ast.Name) and n.test.id == "TYPE_CHECKING"]
    skipped = {id(n) for block in type_checking for n in ast.walk(block)}
    functions = [n for n in ast.walk(tree)
                 if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    nested = {id(n) for f in functions for n in ast.walk(f)}
    found = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        for name in names:
            if name == "mujoco" or name.startswith("mujoco."):
                found.append((node.lineno, name, id(node) not in nested))
    return found

@pytest.mark.slow

def test_carsim_imports_mujoco_only_through_mujoco_gl() -> None:
    # Submodules (mujoco.viewer, mujoco.rendering) may be imported inside functions of a
    # module that took mujoco from carsim.mujoco_gl: mujoco is imported by then.
    offenders = []
    for path in sorted((ROOT / "carsim").rglob("*.py")):
        if path.name == "mujoco_gl.py":
            continue
        text = path.read_text()
        for line, name, top_level in _mujoco_imports(path):
            through = "carsim.mujoco_gl" in text
            if top_level or name == "mujoco" or not through:
                offenders.append(f"{path.relative_to(ROOT)}:{line}: import {name}")
    assert offenders == [], "import mujoco through carsim.mujoco_gl: " + "; ".join(offenders)


def test_scenario_names_are_the_built_in_ones() -> None:
    assert carsim.scenario_names() == list(SCENARIOS)


def test_load_scenario_by_name_and_by_file(tmp_path: Path) -> None:
    assert carsim.load_scenario("circle") == get_scenario("circle")
    path = tmp_path / "short.toml"
    path.write_text('name = "short"\nbase = "lane_change"\nhorizon = 7.0\n')
    for given in (path, str(path)):
        sc = carsim.load_scenario(given)
        assert (sc.name, sc.horizon) == ("short", 7.0)
        assert sc.reference == get_scenario("lane_change").reference


def test_load_scenario_names_the_known_ones_on_a_typo() -> None:
    with pytest.raises(ConfigurationError, match="unknown scenario 'circel'; known: parking"):
        carsim.load_scenario("circel")

@pytest.mark.slow

def test_run_gives_what_run_scenario_gives() -> None:
    result = carsim.run("lane_change", plant="kinematic", horizon=SHORT_HORIZON)
    direct = run_scenario(get_scenario("lane_change").with_(horizon=SHORT_HORIZON),
                          "kinematic")
    assert isinstance(result, RunResult) and result.status == "completed"
    assert set(result.runs) == {"kinematic-continuous", "kinematic-sampled"}
    assert result.scenario.horizon == SHORT_HORIZON
    assert {k: m.value for k, m in result.metrics.items()} == {
        k: m.value for k, m in direct.metrics.items()}
    assert result.value("kinematic_steady_error") == direct.value("kinematic_steady_error")


def test_run_refuses_an_unknown_plant_before_simulating() -> None:
    with pytest.raises(ConfigurationError, match="unknown plant 'bicycle'"):
        carsim.run("lane_change", plant="bicycle", horizon=SHORT_HORIZON)


def _tiny_sweep() -> dict[str, object]:
    return {"name": "tiny", "base": "lane_change", "plant": "kinematic",
            "set": {"horizon": SHORT_HORIZON}, "axes": {"u1": [0.6, 0.8]}}


def test_run_sweep_stores_every_point_and_resumes(tmp_path: Path) -> None:
    spec = parse_sweep(_tiny_sweep())
    first = carsim.run_sweep(spec, tmp_path / "tiny", workers=1, backend="threads",
                             pictures=False)
    assert first.database == tmp_path / "tiny" / "sweep.sqlite" and first.database.is_file()
    assert (first.counts["total"], first.counts["ran"], first.counts["failed"]) == (2, 2, 0)
    assert [row["u1"] for row in first.rows] == [0.6, 0.8]
    assert all(row["status"] != "failed" for row in first.rows)
    assert all(isinstance(row["kinematic_max_error"], float) for row in first.rows)
    assert first.files == []
    again = carsim.run_sweep(spec, tmp_path / "tiny", workers=1, pictures=False)
    assert (again.counts["stored"], again.counts["ran"]) == (2, 0)
    assert again.rows == first.rows


def test_run_sweep_from_a_file_draws_its_pictures(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text('name = "tiny"\nbase = "lane_change"\nplant = "kinematic"\n'
                    f'[set]\nhorizon = {SHORT_HORIZON}\n[axes]\nu1 = [0.6, 0.8]\n')
    result = carsim.run_sweep(path, tmp_path / "out", workers=1)
    assert {f.name for f in result.files} == {"sweep_1d.png", "summary.md"}
    assert all(f.is_file() for f in result.files)


def test_run_sweep_refuses_an_unknown_backend(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError,
                       match="backend 'cluster'; choose one of processes, threads, ray"):
        carsim.run_sweep(parse_sweep(_tiny_sweep()), tmp_path, backend="cluster")
    assert list(tmp_path.iterdir()) == []


def test_load_sweep_resolves_every_point_now(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\nbase = "lane_change"\n[axes]\ncontrol_period = [0.01,'
                    ' 0.0105]\n')
    with pytest.raises(ConfigurationError, match="not an integer multiple"):
        carsim.load_sweep(path)
