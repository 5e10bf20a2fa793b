"""Limits checked before work starts: every bad input is a CarsimError, never a traceback."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from carsim import cli
from carsim.errors import CarsimError, ConfigurationError
from carsim.experiment import run_scenario
from carsim.metric_names import metric_names
from carsim.preflight import MEMORY_LIMIT_ENV, estimate
from carsim.scenario import get_scenario
from carsim.scenario_file import load_scenario_file, scenario_from_toml

ROOT = Path(__file__).resolve().parent.parent
_POINTS = "[[0.0, 0.0], [4.0, 1.0], [8.0, 4.0], [10.0, 8.0], [8.0, 12.0], [4.0, 13.0], [0, 12]]"
_WAYPOINTS = ('base = "waypoints"\nhorizon = 10.0\n[reference]\nkind = "waypoints"\n'
              f"points = {_POINTS}\n")

#: Documents found by fuzzing the loader (each raised a raw exception or was accepted).
FUZZ_FINDINGS = {
    "start = [] (TypeError)": (_WAYPOINTS + "speed = 0.5\nstart = []\n", "invalid value"),
    "control_period = 1e308 (OverflowError)": ('base = "lane_change"\ncontrol_period = 1e308\n',
                                               "longer than the horizon"),
    "timestep = 1e-320 (OverflowError)": ('base = "lane_change"\n[physics]\ntimestep = 1e-320\n',
                                          "timestep"),
    "waypoint speed = 1e88 (scipy ValueError)": (_WAYPOINTS + "speed = 1e88\n", "invalid value"),
    "seed = -1 (ValueError at run time)": ('base = "lane_change"\n[physics]\nseed = -1\n',
                                           "seed -1"),
    "latency longer than the horizon": ('base = "lane_change"\nhorizon = 2.0\n[physics]\n'
                                        "latency = 3.0\n", "latency 3 s must be shorter"),
    "a 100 kB description (10 MB hung matplotlib)": (
        'base = "lane_change"\ndescription = "' + "x" * 100_000 + '"\n', "at most 300"),
    "misspelt tolerance name": ('base = "lane_change"\n[tolerances]\n'
                                "max_trajectory_distanse = 1e-12\n", "unknown key"),
    "goal distance on a goal-less reference": ('base = "circle"\n[tolerances]\n'
                                               "physics_final_goal_distance = 0.1\n",
                                               "needs a reference with a goal"),
    "200 000 nested arrays (RecursionError)": (
        'base = "lane_change"\nx = ' + "[" * 200_000 + "]" * 200_000 + "\n", "nested"),
    "horizon of 1e29 periods": ('base = "lane_change"\nhorizon = 99999999999999999999999999999\n',
                                "periods"),
}


@pytest.mark.parametrize("text, says", FUZZ_FINDINGS.values(), ids=FUZZ_FINDINGS.keys())
def test_fuzz_findings_are_configuration_errors(text: str, says: str) -> None:
    with pytest.raises(ConfigurationError, match=says):
        scenario_from_toml(text)


def test_the_latency_error_names_the_latency() -> None:
    with pytest.raises(ConfigurationError, match=r"latency 0\.0015 s is not an integer multiple"):
        scenario_from_toml('base = "lane_change"\n[physics]\nlatency = 0.0015\n')


def test_a_non_utf8_file_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('base = "lane_change"\ndescription = "caf\u00e9"\n'.encode("latin-1"))
    with pytest.raises(ConfigurationError, match="not UTF-8"):
        load_scenario_file(bad)


def test_a_folder_as_the_scenario_file_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    with pytest.raises(ConfigurationError, match="is a folder"):
        load_scenario_file(folder)
    assert cli.main(["run", str(folder), "--no-video"]) == cli.EXIT_BAD_INPUT


def test_an_oversized_file_is_refused_unread(tmp_path: Path) -> None:
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * 2_000_000 + "\n")
    with pytest.raises(ConfigurationError, match="larger than"):
        load_scenario_file(big)


@pytest.mark.parametrize("option, says", [
    (["--seed", "-1"], "seed -1"),
    (["--speedup", "1e-9"], "frames"),
    (["--speedup", "0"], "--speedup 0.0 must be"),
    (["--speedup", "nan"], "--speedup nan must be"),
    (["--fps", "100000"], "--fps 100000"),
    (["--fps", "0"], "--fps 0"),
    (["--horizon", "1e6"], "GB"),
    (["--horizon", "inf"], "finite"),
    (["--size", "1x2x3"], "WIDTHxHEIGHT"),
    (["--plant", "rocket"], "unknown plant 'rocket'"),
    (["--no-such-option"], "unrecognized"),
])
def test_run_options_are_checked_before_anything_runs(option: list[str], says: str) -> None:
    with pytest.raises(CarsimError, match=says):
        cli.plan_command(["lane_change", *option])


def test_the_memory_estimate_names_estimate_and_limit(monkeypatch) -> None:
    with pytest.raises(ConfigurationError,
                       match=r"about [\d.]+ GB \(100,000,001 samples x 3 run\(s\)\), above"
                             r" the limit of 4 GB"):
        cli.plan_command(["lane_change", "--horizon", "1e6", "--no-video"])
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "10")  # 10 MB: below the interpreter itself
    with pytest.raises(ConfigurationError, match="above the limit"):
        run_scenario(get_scenario("lane_change"), "kinematic")  # the API checks it too


def test_the_estimate_grows_with_samples_runs_and_frames() -> None:
    small = estimate(40.0, 0.01, "kinematic")
    assert estimate(400.0, 0.01, "kinematic").memory_bytes > small.memory_bytes
    assert estimate(40.0, 0.01, "both").memory_bytes > small.memory_bytes
    assert estimate(40.0, 0.01, "kinematic", frames=1000).memory_bytes > small.memory_bytes


@pytest.mark.slow
def test_a_check_the_chosen_plants_cannot_make_is_said_skipped(tmp_path: Path,
                                                               capsys) -> None:
    rc = cli.main(["run", "lane_change", "--plant", "kinematic", "--horizon", "1",
                   "--out", str(tmp_path / "rep")])
    out = capsys.readouterr().out
    assert rc == cli.EXIT_PASSED
    assert "checks skipped" in out and "physics_steady_error" in out
    assert "n/a" not in out and "nan" not in out


def test_metric_names_match_a_kinematic_run() -> None:
    sc = get_scenario("parking").with_(horizon=1.0)
    assert set(run_scenario(sc, "kinematic").metrics) == metric_names("kinematic", True)


@pytest.mark.slow
@pytest.mark.parametrize("name, plant", [("parking", "both"), ("lane_change", "physics")])
def test_metric_names_match_a_physics_run(name: str, plant: str) -> None:
    sc = get_scenario(name).with_(horizon=1.0)
    has_goal = sc.reference.goal is not None
    assert set(run_scenario(sc, plant).metrics) == metric_names(plant, has_goal)


def _carsim(args: list[str], tmp_path: Path, gl: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=gl, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "carsim.cli", *args], capture_output=True,
                          text=True, cwd=tmp_path, env=env, timeout=300)


@pytest.mark.slow
def test_a_bogus_gl_backend_does_not_matter_without_video(tmp_path: Path) -> None:
    proc = _carsim(["run", "lane_change", "--horizon", "1", "--no-video"], tmp_path, "bogus")
    assert proc.returncode in (cli.EXIT_PASSED, cli.EXIT_CHECK_FAILED), proc.stderr
    assert (tmp_path / "renders" / "lane_change" / "physics.csv").is_file()


@pytest.mark.slow
def test_a_bogus_gl_backend_is_reported_before_the_simulation(tmp_path: Path) -> None:
    proc = _carsim(["run", "lane_change", "--horizon", "1"], tmp_path, "bogus")
    assert proc.returncode == cli.EXIT_BAD_INPUT
    assert "MUJOCO_GL='bogus' cannot render a video" in proc.stderr
    assert "running" not in proc.stdout and not (tmp_path / "renders").exists()


def test_validate_refuses_an_oversized_run_before_starting_any(capsys) -> None:
    assert cli.main(["validate", "lane_change", "--horizon", "1e6"]) == cli.EXIT_BAD_INPUT
    assert "above the limit" in capsys.readouterr().err


@pytest.mark.slow
def test_a_backend_that_cannot_render_is_found_before_the_simulation(tmp_path: Path) -> None:
    # glfw without a display never renders on Linux; the check must speak before the run.
    env_display = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    env = dict(os.environ, MUJOCO_GL="glfw", PYTHONPATH=str(ROOT), **env_display)
    proc = subprocess.run([sys.executable, "-m", "carsim.cli", "run", "lane_change",
                           "--horizon", "1"], capture_output=True, text=True, cwd=tmp_path,
                          env=env, timeout=300)
    assert proc.returncode == cli.EXIT_BAD_INPUT
    assert "cannot create an off-screen OpenGL context" in proc.stderr
    assert "running" not in proc.stdout and not (tmp_path / "renders").exists()
