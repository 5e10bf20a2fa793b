"""The command line, the scenario scripts and the report folder."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from carsim import cli
from carsim.cli import main, scenario_main
from carsim.experiment import run_scenario
from carsim.report import metrics_document, summary_table, write_report
from carsim.scenario import SCENARIOS, get_scenario
from carsim.scenario_file import resolve_scenario

ROOT = Path(__file__).resolve().parent.parent
#: Columns every CSV must carry (issue: at least these, theta unwrapped).
REQUIRED_COLUMNS = {"t", "x", "y", "theta", "psi", "u1", "x_ref", "y_ref", "u2", "psi_cmd",
                    "e_x", "e_y"}
#: Horizon of the shortened script runs [s].
SHORT_HORIZON = "6"
#: A distance recomputed from the CSV's repr floats by another formula: rounding only [m].
RECOMPUTE_ATOL = 1e-12


def _columns(path: Path) -> list[str]:
    with path.open() as fh:
        return next(csv.reader(fh))


def _read_xy(path: Path) -> list[tuple[float, float]]:
    with path.open(newline="") as fh:
        return [(float(row["x"]), float(row["y"])) for row in csv.DictReader(fh)]


def test_list_names_every_scenario(capsys) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in SCENARIOS:
        assert name in out


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in SCENARIOS if n != "parking"])
def test_scenario_scripts_run_shortened(tmp_path: Path, name: str) -> None:
    out = tmp_path / name
    proc = subprocess.run([sys.executable, str(ROOT / "scenarios" / f"{name}.py"),
                           "--horizon", SHORT_HORIZON, "--no-video", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"]["name"] == name and doc["scenario"]["horizon"] == 6.0
    assert doc["metrics"]["max_trajectory_distance"]["unit"] == "m"
    for f in ("kinematic.csv", "physics.csv"):
        assert set(_columns(out / f)) >= REQUIRED_COLUMNS
    assert (out / "paper_panels.png").stat().st_size > 10_000
    assert (out / "difference.png").stat().st_size > 10_000
    assert "report:" in proc.stdout


@pytest.mark.slow
def test_circle_script_runs_in_full(tmp_path: Path, scenario_run, monkeypatch) -> None:
    """``scenarios/circle.py`` at full length: the report is written and every check passes.

    The script's entry point runs in this process on the session's one 400 s run of the
    circle (shared with test_agreement.py); the script file itself runs as a process,
    shortened, in :func:`test_scenario_scripts_run_shortened`.
    """
    asked = []

    def shared_run(sc, plant="both", **kw):
        asked.append((sc, plant))
        return scenario_run(sc.name)

    monkeypatch.setattr(cli, "run_scenario", shared_run)
    out = tmp_path / "circle"
    assert scenario_main("circle", ["--no-video", "--out", str(out)]) == 0
    # the paper's circle, unmodified, through both plants
    assert asked == [(get_scenario("circle"), ("kinematic", "physics"))]
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"]["horizon"] == 400.0
    assert all(c["passed"] for c in doc["checks"]), doc["checks"]
    # The reported distance between the cars is the one in the report's own CSVs.
    phys, kin = _read_xy(out / "physics.csv"), _read_xy(out / "kinematic.csv")
    assert len(phys) == len(kin) == 40_001
    dist = max(math.dist(p, k) for p, k in zip(phys, kin, strict=True))
    assert doc["metrics"]["max_trajectory_distance"]["value"] == pytest.approx(
        dist, abs=RECOMPUTE_ATOL)


def test_validate_fails_on_a_broken_tolerance(tmp_path: Path, capsys) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "broken"\nbase = "lane_change"\nhorizon = 5.0\n'
                      "[tolerances]\nphysics_steady_error = 1e-9\n"
                      "max_trajectory_distance = 0.02\n")
    assert main(["validate", str(broken)]) == 1
    out = capsys.readouterr().out
    assert "broken" in out and "FAIL" in out and "1 passed, 1 failed" in out


def test_validate_passes_on_a_sound_scenario(tmp_path: Path, capsys) -> None:
    sound = tmp_path / "sound.toml"
    # [tolerances] extends the base's checks: lane_change's steady-error bound is kept, and
    # loosened here because 5 s is too short to settle
    sound.write_text('name = "sound"\nbase = "lane_change"\nhorizon = 5.0\n'
                     "[tolerances]\nmax_trajectory_distance = 0.02\n"
                     "physics_steady_error = 1.0\n")
    assert main(["validate", str(sound)]) == 0
    assert "2 passed, 0 failed" in capsys.readouterr().out


def test_bad_scenario_file_exits_2_with_the_reason(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "circle"\nhorizn = 3\n')
    assert main(["run", str(bad), "--no-video", "--out", str(tmp_path / "o")]) == 2
    assert "unknown key 'horizn'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("option", "match"), [
    (["--size", "641x480"], "odd"), (["--size", "big"], "WIDTHxHEIGHT"),
    (["--fps", "0"], "fps"), (["--speedup", "-2"], "speedup"),
])
def test_bad_video_options_fail_before_the_run(tmp_path: Path, capsys, option, match) -> None:
    assert main(["run", "circle", *option, "--out", str(tmp_path / "o")]) == 2
    captured = capsys.readouterr()
    assert match in captured.err and "running" not in captured.out
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_report_is_written_whole_or_not_at_all(tmp_path: Path) -> None:
    result = run_scenario(get_scenario("lane_change").with_(horizon=2.0), "kinematic")
    out = tmp_path / "report"

    def failing_video(path: Path) -> None:
        path.write_bytes(b"half a video")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        write_report(result, out, failing_video)
    assert list(tmp_path.iterdir()) == []
    write_report(result, out)
    assert (out / "metrics.json").exists()
    with pytest.raises(RuntimeError):  # a failed rewrite keeps the previous report
        write_report(result, out, failing_video)
    assert (out / "metrics.json").exists() and not (out / "video.mp4").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


def test_metrics_document_is_strict_json_with_every_check() -> None:
    sc = get_scenario("lane_change").with_(
        horizon=1.0, tolerances={"kinematic_max_error": 10.0, "physics_steady_error": 1.0})
    result = run_scenario(sc, "kinematic")
    doc = metrics_document(result)
    json.dumps(doc, allow_nan=False)  # no NaN or inf literals: any JSON reader takes it
    assert doc["scenario"]["name"] == "lane_change" and doc["scenario"]["horizon"] == 1.0
    assert doc["metrics"]["kinematic_max_error"]["unit"] == "m"
    assert set(doc["events"]) == {"kinematic-continuous", "kinematic-sampled"}
    checks = {c["metric"]: c for c in doc["checks"]}
    assert checks["kinematic_max_error"]["passed"]
    # the physics metric of a kinematic-only run does not exist: the check is skipped, named
    # as such, and never counted as passed
    assert "physics_steady_error" not in checks
    assert doc["skipped_checks"] == ["physics_steady_error"]
    table = summary_table(result)
    assert "check kinematic_max_error <= 10" in table and "PASS" in table
    skipped_row = next(r for r in table.splitlines() if "physics_steady_error" in r)
    assert "skipped" in skipped_row and "PASS" not in skipped_row


@pytest.mark.slow
@pytest.mark.render
def test_main_job_parking_with_video(tmp_path: Path) -> None:
    """The README's first command: the paper's parking, both plants, report and video."""
    import imageio.v3 as iio

    out = tmp_path / "parking"
    proc = subprocess.run([sys.executable, str(ROOT / "scenarios" / "parking.py"),
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    if proc.returncode == 2 and "libegl1" in proc.stderr:  # no GL context: says what to install
        pytest.skip(proc.stderr.strip().splitlines()[-1])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"]["horizon"] == 100.0
    assert doc["checks"] and all(c["passed"] for c in doc["checks"]), doc["checks"]
    frames = iio.imread(out / "video.mp4", index=None)
    # The video ends TAIL_SECONDS (at 1x) after the car comes to rest within REST_DISTANCE
    # of where it ends, at 30 frame/s; the run goes on to 100 s.
    from carsim.render.video import REST_DISTANCE, TAIL_SECONDS

    t, x, y = (np.array(c) for c in zip(*((float(r["t"]), float(r["x"]), float(r["y"]))
                                           for r in csv.DictReader(
                                               (out / "physics.csv").open())), strict=True))
    rest = t[np.flatnonzero(np.hypot(x - x[-1], y - y[-1]) > REST_DISTANCE)[-1] + 1]
    assert rest < 90.0  # the parked car: most of the run's end is cut
    assert frames.shape == (math.floor((rest + TAIL_SECONDS) * 30 + 1e-9) + 1, 480, 640, 3)
    assert frames[-1].std() > 10.0  # a picture, not a blank frame


def test_banner_shows_the_scenario_as_it_will_run(tmp_path: Path) -> None:
    from carsim.cli import run_banner

    shortened = get_scenario("parking").with_(horizon=5.0)
    text = run_banner(shortened, "both")
    assert "horizon 5 s" in text and "100 s" not in text
    moved = tmp_path / "moved.toml"
    moved.write_text('base = "parking"\n[initial]\nx = 3.0\ny = 7.0\n')
    text = run_banner(resolve_scenario(str(moved)), "kinematic")
    assert "x = 3 m, y = 7 m" in text and "(1, 10)" not in text.split("reference")[0]
    assert "through plant(s): kinematic" in text


def test_a_shortened_run_says_its_steady_window_changed(capsys) -> None:
    from carsim.cli import _apply_overrides, build_parser

    args = build_parser().parse_args(["run", "circle", "--horizon", "50"])
    sc = _apply_overrides(get_scenario("circle"), args)
    assert sc.steady_seconds == 12.5
    note = capsys.readouterr().out
    assert "steady window of 100 s does not fit the 50 s horizon" in note and "12.5 s" in note


def test_version_names_carsim_and_mujoco(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("carsim 0.") and "mujoco 4." in out


def test_summary_shows_mm_scale_lengths_in_mm() -> None:
    sc = get_scenario("lane_change").with_(horizon=2.0, tolerances={})
    result = run_scenario(sc, "kinematic")
    value = result.value("sampling_max_distance")
    assert 1e-4 < value < 1e-2  # the precondition: a sub-centimetre length
    row = next(r for r in summary_table(result).splitlines()
               if r.startswith("sampling_max_distance"))
    number, unit = row.split()[-2:]
    assert unit == "mm" and abs(float(number) * 1e-3 - value) <= 5e-3 * value, row
