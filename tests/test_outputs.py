"""Report folders: carsim replaces only what it wrote, one run at a time, and says so."""

import json
import os
from pathlib import Path

import pytest

from carsim import cli
from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.outputs import (
    MARKER_NAME,
    DestinationBusyError,
    OutputError,
    claim,
    default_destination,
    is_report_folder,
)
from carsim.report import write_report
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_toml

#: Length of the runs written here [s]: the shortest that gives a whole report.
SHORT = 1.0


@pytest.fixture(autouse=True)
def _plots_as_stubs(monkeypatch) -> None:
    """The folder rules do not depend on the plots' content; drawing them takes ~0.5 s."""
    monkeypatch.setattr("carsim.report.paper_panels", lambda *a, **k: None)
    monkeypatch.setattr("carsim.report.difference_panels", lambda *a, **k: None)
    monkeypatch.setattr("carsim.report.save_figure",
                        lambda fig, path: Path(path).write_bytes(b"\x89PNG stub"))


@pytest.fixture(scope="module")
def kinematic_result():
    """A one-second kinematic run of the lane change (no physics: fast)."""
    return run_scenario(get_scenario("lane_change").with_(horizon=SHORT), "kinematic")


def test_a_report_folder_carries_the_marker(tmp_path: Path, kinematic_result) -> None:
    out = tmp_path / "rep"
    replaced = write_report(kinematic_result, out)
    assert is_report_folder(out) and replaced.kind == "new"
    doc = json.loads((out / MARKER_NAME).read_text())
    assert doc["written_by"] == "carsim" and doc["scenario"] == "lane_change"


def test_an_existing_file_is_refused_and_kept(tmp_path: Path, kinematic_result) -> None:
    precious = tmp_path / "thesis.tex"
    precious.write_text("years of work")
    with pytest.raises(OutputError, match="--force"):
        write_report(kinematic_result, precious)
    assert precious.read_text() == "years of work"
    assert [p.name for p in tmp_path.iterdir()] == ["thesis.tex"]  # no temporary left


def test_a_folder_without_the_marker_is_refused_and_kept(tmp_path: Path,
                                                         kinematic_result) -> None:
    mine = tmp_path / "data"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match="did not write .*another --out.*--force"):
        write_report(kinematic_result, mine)
    assert (mine / "notes.txt").read_text() == "keep me"


def test_force_replaces_a_folder_carsim_did_not_write(tmp_path: Path,
                                                      kinematic_result) -> None:
    mine = tmp_path / "data"
    mine.mkdir()
    (mine / "notes.txt").write_text("replace me")
    replaced = write_report(kinematic_result, mine, force=True)
    assert replaced.kind == "forced" and "notes.txt" in replaced.dropped
    assert is_report_folder(mine) and not (mine / "notes.txt").exists()


def test_an_empty_folder_is_used(tmp_path: Path, kinematic_result) -> None:
    (tmp_path / "empty").mkdir()
    assert write_report(kinematic_result, tmp_path / "empty").kind == "new"


@pytest.mark.parametrize("where", ["cwd", "parent_of_cwd", "home", "root"])
def test_protected_folders_are_refused_even_with_force(tmp_path: Path, monkeypatch,
                                                       where: str) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    target = {"cwd": Path("."), "parent_of_cwd": tmp_path, "home": tmp_path / "home",
              "root": Path("/")}[where]
    with pytest.raises(OutputError, match="refusing"):
        claim(target, "x", force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "work"]


def test_replacing_a_report_lists_what_is_gone(tmp_path: Path, kinematic_result) -> None:
    out = tmp_path / "rep"
    write_report(kinematic_result, out)
    (out / "video.mp4").write_bytes(b"old video")  # as a physics run with video left it
    replaced = write_report(kinematic_result, out)
    assert replaced.kind == "report" and replaced.dropped == ["video.mp4"]
    assert "video.mp4" in replaced.describe() and "replaced the previous report" in \
        replaced.describe()
    assert not (out / "video.mp4").exists()


def test_a_second_run_into_a_held_folder_fails_at_once(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    with claim(out, "x"), pytest.raises(DestinationBusyError, match=f"pid {os.getpid()}"):
        claim(out, "x")
    with claim(out, "x") as dest:  # released: free again, and the lock file is gone after
        assert dest.tmp.is_dir()
    assert not any(p.name.endswith(".lock") for p in tmp_path.iterdir())


def test_stale_temporaries_are_removed_and_never_taken_for_reports(tmp_path: Path) -> None:
    stale = tmp_path / ".rep.tmp-abc123"
    stale.mkdir()
    (stale / MARKER_NAME).write_text('{"written_by": "carsim"}')
    old = tmp_path / ".rep.old-xyz"
    (old / "rep").mkdir(parents=True)
    other = tmp_path / ".other.tmp-1"
    other.mkdir()
    with claim(tmp_path / "rep", "x") as dest:
        assert sorted(p.name for p in dest.stale_removed) == [".rep.old-xyz", ".rep.tmp-abc123"]
        assert dest.kind == "new"
    assert not stale.exists() and not old.exists() and other.exists()


def test_free_space_is_checked_before_the_run(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="not enough free space"):
        claim(tmp_path / "rep", "x", needed_bytes=10**18)
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_destination_fails_before_the_simulation(tmp_path: Path, monkeypatch,
                                                               capsys) -> None:
    def no_run(*_: object, **__: object) -> None:
        raise AssertionError("the simulation must not start")

    monkeypatch.setattr(cli, "run_scenario", no_run)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc = cli.main(["run", "lane_change", "--no-video", "--out", str(blocker / "sub")])
    assert rc == cli.EXIT_BAD_INPUT
    assert "cannot create the folder" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["", "   ", "/abs/dir", "../../x", "a/b", "..", ".", "a\\b",
                                  ".hidden", "tab\there", "x" * 201,
                                  "\u00e9" * 101])
def test_scenario_names_that_are_not_plain_folder_names_are_refused(name: str) -> None:
    with pytest.raises(ConfigurationError, match="name"):
        scenario_from_toml(f'base = "lane_change"\nname = {json.dumps(name)}\n')


def test_the_default_destination_is_renders_in_the_working_directory(tmp_path: Path,
                                                                      monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert default_destination("lane_change") == tmp_path / "renders" / "lane_change"


def test_out_dot_is_refused_without_leftovers(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "lane_change", "--no-video", "--out", "."]) == cli.EXIT_BAD_INPUT
    assert "refusing" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_kinematic_rerun_says_it_drops_the_physics_files(tmp_path: Path, capsys) -> None:
    out = str(tmp_path / "rep")
    common = ["--horizon", str(SHORT), "--no-video", "--out", out]
    # A one-second lane change fails its steady-error check (exit 1); the report is written.
    assert cli.main(["run", "lane_change", *common]) == cli.EXIT_CHECK_FAILED
    capsys.readouterr()
    cli.main(["run", "lane_change", "--plant", "kinematic", *common])
    said = capsys.readouterr().out
    assert "replaced the previous report" in said
    assert "difference.png, physics.csv" in said


@pytest.mark.slow
def test_a_killed_run_blocks_nobody_and_its_leftovers_go(tmp_path: Path) -> None:
    """Real processes: a running carsim holds the folder; SIGKILL frees it; the next run
    removes the killed run's temporary folder and says so."""
    import signal
    import subprocess
    import sys
    import time

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    cmd = [sys.executable, "-m", "carsim.cli", "run", "circle", "--no-video"]
    first = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        renders = tmp_path / "renders"
        deadline = time.monotonic() + 120
        while not list(renders.glob(".circle.tmp-*")) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert list(renders.glob(".circle.tmp-*")), "the first run never started"
        second = subprocess.run([*cmd, "--horizon", "1"], cwd=tmp_path, env=env,
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == cli.EXIT_BAD_INPUT
        assert f"another carsim run (pid {first.pid})" in second.stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    third = subprocess.run([*cmd, "--horizon", "1", "--plant", "kinematic"], cwd=tmp_path,
                           env=env, capture_output=True, text=True, timeout=120)
    assert third.returncode == cli.EXIT_PASSED, third.stderr
    assert "left in" in third.stdout and "by a killed run" in third.stdout
    assert sorted(p.name for p in renders.iterdir()) == ["circle"]
    assert is_report_folder(renders / "circle")



def test_a_refused_claim_leaves_no_empty_parents(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="not enough free space"):
        claim(tmp_path / "a" / "b" / "c" / "rep", "x", needed_bytes=10**18)
    assert not (tmp_path / "a").exists()
    (tmp_path / "kept").mkdir()  # a parent that was there stays
    with pytest.raises(OutputError):
        claim(tmp_path / "kept" / "new" / "rep", "x", needed_bytes=10**18)
    assert (tmp_path / "kept").is_dir() and not (tmp_path / "kept" / "new").exists()


def test_a_mount_point_is_refused_before_the_run(tmp_path: Path, monkeypatch) -> None:
    mount = tmp_path / "usb"
    mount.mkdir()
    real = os.path.ismount
    monkeypatch.setattr(os.path, "ismount", lambda p: Path(p) == mount or real(p))
    with pytest.raises(OutputError, match="is a mount point"):
        claim(mount, "x")


def test_replacing_lists_subfolders_and_links_and_keeps_what_links_point_to(
        tmp_path: Path, kinematic_result) -> None:
    out = tmp_path / "rep"
    write_report(kinematic_result, out)
    (out / "notes").mkdir()
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    (out / "data").symlink_to(target, target_is_directory=True)
    replaced = write_report(kinematic_result, out)
    assert {"notes/", "data@"} <= set(replaced.dropped)
    assert "notes/" in replaced.describe() and "data@" in replaced.describe()
    assert (target / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize(("parts", "says"), [(["x" * 300], "a folder name of 300 bytes"),
                                             (["y" * 200] * 25, "a path of")])
def test_an_overlong_out_is_a_one_line_error(tmp_path: Path, capsys, parts, says) -> None:
    out = tmp_path.joinpath(*parts)
    rc = cli.main(["run", "lane_change", "--no-video", "--horizon", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and says in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
