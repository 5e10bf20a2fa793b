"""carsim installed like a library: built-in sweeps as package data, by name; outputs under the
working directory; nothing written into the checkout by tests or builds."""

from __future__ import annotations

import fnmatch
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from carsim.errors import ConfigurationError
from carsim.kinematics import CarState
from carsim.sweep.builtin import SWEEPS_DIR, builtin_sweeps, sweep_path
from carsim.sweep.command import default_out, main, runs_physics
from carsim.sweep.resolve import check_points
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parent.parent
BUILTIN = ("actuators", "control_rate", "departure", "departure_boundary", "departure_tyres",
           "departure_tyres_boundary", "latency_noise", "parking_roa", "parking_roa_boundary",
           "parking_slice", "parking_slice_boundary", "speed", "speed_friction",
           "speed_friction_boundary")


def test_the_builtin_sweeps_live_in_the_package_and_resolve_by_name():
    assert SWEEPS_DIR == ROOT / "carsim" / "sweeps"
    assert tuple(builtin_sweeps()) == BUILTIN
    assert sweep_path("control_rate") == SWEEPS_DIR / "control_rate.toml"
    spec = load_sweep(sweep_path("speed"))  # its base is found beside it (bases/)
    assert spec.name == "speed" and spec.base == "bases/circle_tight.toml"
    assert not (ROOT / "sweeps").exists()


def test_a_path_is_a_file_and_an_unknown_name_lists_the_builtins(tmp_path):
    assert sweep_path("my.toml") == Path("my.toml")
    (tmp_path / "control_rate").write_text("")  # a local file is taken as given, by path
    assert sweep_path(tmp_path / "control_rate") == tmp_path / "control_rate"
    with pytest.raises(ConfigurationError, match="unknown sweep 'contrl_rate'.*control_rate,"):
        sweep_path("contrl_rate")


def test_sweep_list_prints_every_builtin_with_its_description(capsys):
    assert main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(BUILTIN)
    for line, name in zip(lines, BUILTIN, strict=True):
        with (SWEEPS_DIR / f"{name}.toml").open("rb") as fh:
            description = tomllib.load(fh)["description"]
        assert line.endswith(f"  {description}")


def test_no_sweep_and_list_with_a_sweep_are_one_line_errors(capsys):
    assert main([]) == 2
    assert "give a sweep" in capsys.readouterr().err
    assert main(["--list", "speed"]) == 2
    assert "--list takes no sweep" in capsys.readouterr().err


def test_the_default_output_folder_is_under_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = load_sweep(sweep_path("control_rate"))
    assert default_out(spec) == tmp_path / "renders" / "sweeps" / "control_rate"


def test_every_sweep_file_is_package_data():
    with (ROOT / "pyproject.toml").open("rb") as fh:
        patterns = tomllib.load(fh)["tool"]["setuptools"]["package-data"]["carsim"]
    files = [str(p.relative_to(SWEEPS_DIR.parent)) for p in SWEEPS_DIR.rglob("*")
             if p.is_file()]
    assert len(files) >= len(BUILTIN)
    left_out = [f for f in files if not any(fnmatch.fnmatch(f, pat) for pat in patterns)]
    assert not left_out


@pytest.mark.slow
@pytest.mark.parametrize("name", BUILTIN)
def test_every_builtin_sweep_is_valid_to_its_last_point(name):
    spec = load_sweep(sweep_path(name))
    points = sweep_points(spec)
    check_points(spec, points, runs_physics(spec))
    assert len(points) == math.prod(len(a.values or ()) for a in spec.axes)


def test_a_test_runs_outside_the_checkout_and_mujoco_logs_land_there():
    from carsim.errors import SimulationError
    from carsim.physics import MujocoPlant
    from carsim.plant import Command

    cwd = Path.cwd().resolve()
    assert cwd != ROOT and ROOT not in cwd.parents
    log = ROOT / "MUJOCO_LOG.TXT"
    before = log.stat().st_mtime_ns if log.exists() else None
    p = MujocoPlant()
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.0)
    p.data.qvel[0] = math.nan  # MuJoCo warns (and its default handler logs) on the next step
    with pytest.raises(SimulationError):
        p.advance(Command(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, math.pi / 3), 0.01)
    assert (cwd / "MUJOCO_LOG.TXT").is_file()
    assert (log.stat().st_mtime_ns if log.exists() else None) == before


def test_parse_sweep_without_a_file_has_a_default_name():
    spec = parse_sweep({"base": "circle", "axes": {"u1": [0.5, 0.6]}})
    assert spec.name == "sweep"


@pytest.mark.slow
def test_building_from_the_checkout_leaves_no_build_folder():
    """What ``pip install <dir>`` runs in the tree (setuptools' build and egg_info, which
    default to ./build and ./carsim.egg-info); .ci/wheel-check checks the wheel itself."""
    before = {p.name for p in ROOT.iterdir()}
    proc = subprocess.run([sys.executable, "setup.py", "-q", "build", "egg_info"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert not ({p.name for p in ROOT.iterdir()} - before)
