"""Sweeps held to the standard of runs (issue 20): nothing of the user's overwritten, no input
silently dropped or mixed, every point checked before anything runs."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from carsim.errors import ConfigurationError
from carsim.metric_names import metric_names
from carsim.outputs import MARKER_NAME, folder_lock
from carsim.scenario import get_scenario
from carsim.sweep.command import main
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.runrow import run_row
from carsim.sweep.spec import ROW_NUMBERS, parse_sweep

#: A sweep of two short kinematic runs: the cheapest real sweep.
TINY = """
name = "tiny"
base = "lane_change"
plant = "kinematic"
[set]
horizon = 0.5
[axes]
u1 = [0.5, 0.6]
"""
#: Options of a quick run of TINY: no process pool, no pictures.
QUICK = ["--backend", "threads", "--workers", "1", "--no-pictures"]


def tiny(tmp_path: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def stored(db: Path) -> int:
    with sqlite3.connect(db) as con:
        return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])


# --------------------------------------------------------------------------- output folders


@pytest.mark.parametrize("export", [False, True])
def test_a_folder_of_the_users_files_is_refused_and_left_as_it_was(tmp_path, capsys, export):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    mine = {"summary.md": "my notes", "sweep_2d.png": "my figure", "sweep.csv": "my table"}
    for name, text in mine.items():
        (thesis / name).write_text(text)
    args = [str(tiny(tmp_path)), "--out", str(thesis), *QUICK] + (["--export", "csv"]
                                                                   if export else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert ("carsim did not write" in err) if not export else ("no sweep store" in err)
    assert {p.name: p.read_text() for p in thesis.iterdir()} == mine


def test_the_dry_run_says_that_the_sweep_would_be_refused(tmp_path, capsys):
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "summary.md").write_text("mine")
    args = [str(tiny(tmp_path)), "--out", str(tmp_path / "thesis"), "--dry-run"]
    assert main([*args, "--workers", "1"]) == 0
    assert "note: the sweep would be refused" in capsys.readouterr().out
    assert [p.name for p in (tmp_path / "thesis").iterdir()] == ["summary.md"]


def test_the_working_directory_is_refused_even_with_force(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "summary.md").write_text("mine")
    f = tiny(tmp_path)
    for extra in ([], ["--force"]):
        assert main([str(f), "--out", ".", *QUICK, *extra]) == 2
        assert "it is the working directory" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.md", "tiny.toml"]


def test_a_new_folder_gets_the_sweep_marker_and_is_added_to_on_the_next_run(tmp_path, capsys):
    out = tmp_path / "o"
    f = tiny(tmp_path)
    assert main([str(f), "--out", str(out), *QUICK]) == 0
    marker = json.loads((out / MARKER_NAME).read_text())
    assert marker["written_by"] == "carsim" and marker["sweep"] == "tiny"
    assert main([str(f), "--out", str(out), *QUICK]) == 0
    assert "2 runs, 2 already stored, 0 run now" in capsys.readouterr().out
    assert stored(out / "sweep.sqlite") == 2


def test_force_replaces_a_foreign_folder_and_lists_what_went(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "sub").mkdir(parents=True)
    (out / "notes.txt").write_text("x")
    (out / "sub" / "data.bin").write_text("y")
    assert main([str(tiny(tmp_path)), "--out", str(out), *QUICK, "--force"]) == 0
    text = capsys.readouterr().out
    assert "replaced a folder carsim did not write (--force)" in text
    assert "notes.txt" in text and "sub/data.bin" in text
    assert not (out / "notes.txt").exists() and (out / MARKER_NAME).is_file()


def test_a_run_report_is_not_taken_for_a_sweep_folder(tmp_path, capsys):
    report = tmp_path / "rep"
    report.mkdir()
    (report / MARKER_NAME).write_text(json.dumps({"written_by": "carsim",
                                                  "scenario": "lane_change"}))
    (report / "metrics.json").write_text("{}")
    assert main([str(tiny(tmp_path)), "--out", str(report), *QUICK]) == 2
    assert "a run report, not a sweep folder" in capsys.readouterr().err
    assert (report / "metrics.json").read_text() == "{}"


def test_a_second_writer_of_a_sweep_folder_fails_at_once(tmp_path, capsys):
    out = tmp_path / "o"
    with folder_lock(out):  # what a running sweep holds
        assert main([str(tiny(tmp_path)), "--out", str(out), *QUICK]) == 2
    assert "another carsim run" in capsys.readouterr().err
    assert not (out / "sweep.sqlite").exists()


def test_export_with_no_store_is_refused_and_creates_nothing(tmp_path, capsys):
    out = tmp_path / "nothing"
    assert main([str(tiny(tmp_path)), "--out", str(out), "--export", "csv"]) == 2
    assert "no sweep store" in capsys.readouterr().err
    assert not out.exists()


def test_dry_run_and_export_do_not_write_the_store(tmp_path):
    out = tmp_path / "o"
    f = tiny(tmp_path)
    assert main([str(f), "--out", str(out), *QUICK]) == 0
    db = out / "sweep.sqlite"
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main([str(f), "--out", str(out), "--dry-run", "--workers", "1"]) == 0
    assert main([str(f), "--out", str(out), "--export", "csv"]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert after.pop("sweep.csv") and after == before
    assert stored(db) == 2


@pytest.mark.parametrize("name", ["", " ", "a/b", ".hidden"])
def test_a_name_that_is_no_folder_name_is_refused(name):
    with pytest.raises(ConfigurationError, match="name"):
        parse_sweep({"name": name, "base": "circle", "axes": {"u1": [0.5, 0.6]}})


# --------------------------------------------------------------------------- the store's owner


def test_a_store_of_another_sweep_is_refused_unless_appending(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(tiny(tmp_path)), "--out", str(out), *QUICK]) == 0
    other = tiny(tmp_path, TINY.replace('"tiny"', '"other"').replace("0.5\n[axes]",
                                                                     "0.4\n[axes]"), "o.toml")
    assert main([str(other), "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err
    assert "belongs to another sweep definition" in err
    assert "name: 'tiny' there, 'other' here" in err and "set:" in err
    assert main([str(other), "--out", str(out), "--export", "csv"]) == 2
    assert stored(out / "sweep.sqlite") == 2
    assert main([str(other), "--out", str(out), *QUICK, "--append"]) == 0
    assert stored(out / "sweep.sqlite") == 4


def test_more_values_on_the_same_axes_are_the_same_sweep(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(tiny(tmp_path)), "--out", str(out), *QUICK]) == 0
    more = tiny(tmp_path, TINY.replace("[0.5, 0.6]", "[0.5, 0.6, 0.7]"))
    assert main([str(more), "--out", str(out), *QUICK]) == 0
    assert "3 runs, 2 already stored, 1 run now" in capsys.readouterr().out


# --------------------------------------------------------------------------- sweep files


@pytest.mark.parametrize("doc", [
    {"axes": {"physics.latency": [0.0, 0.01], "physics": {"latency": [0.02]}}},
    {"set": {"physics.latency": 0.01, "physics": {"latency": 0.02}}, "axes": {"u1": [0.5]}},
    {"set": {"physics": {"latency": 0.02}, "physics.latency": 0.01}, "axes": {"u1": [0.5]}},
])
def test_a_key_written_two_ways_is_refused(doc):
    with pytest.raises(ConfigurationError, match="'physics.latency' is given twice"):
        parse_sweep({"base": "lane_change", **doc})


def test_misspelt_metrics_are_refused_and_every_known_one_is_accepted():
    with pytest.raises(ConfigurationError, match="unknown metric.*'max_trajectory_distnce'"):
        parse_sweep({"base": "circle", "metrics": ["max_trajectory_distnce"],
                     "axes": {"u1": [0.5, 0.6]}})
    every = sorted(metric_names("both", has_goal=True) | set(ROW_NUMBERS))
    assert parse_sweep({"base": "circle", "metrics": every,
                        "axes": {"u1": [0.5, 0.6]}}).metrics == tuple(every)


def test_the_row_numbers_a_sweep_may_draw_are_those_of_a_real_row():
    row = run_row(get_scenario("lane_change").with_(horizon=0.5), "both")
    numbers = {k for k, v in row.items() if isinstance(v, int | float) and not isinstance(v, bool)}
    assert set(ROW_NUMBERS) - {"error_time"} <= numbers  # error_time: of failed rows
    assert set(row["metrics"]) <= metric_names("both", has_goal=True)


@pytest.mark.parametrize("table", ["set", "axes"])
@pytest.mark.parametrize("key", ["name", "description"])
def test_a_name_or_description_key_says_that_it_labels_runs(table, key):
    value = ["a", "b"] if table == "axes" else "a"
    extra = {} if table == "axes" else {"axes": {"u1": [0.5, 0.6]}}
    with pytest.raises(ConfigurationError, match=f"'{key}' labels a run"):
        parse_sweep({"base": "circle", table: {key: value}, **extra})


@pytest.mark.parametrize(("key", "values", "shown"), [
    ("u1", [1, 1.0], "u1=1"), ("physics.latency", [0.0, -0.0], "physics.latency=0"),
    ("initial.theta", [0.0, -0.0], "initial.theta=0")])
def test_duplicate_points_are_detected(key, values, shown):
    with pytest.raises(ConfigurationError, match=f"points #0 \\({shown}\\) and #1 .* same run"):
        sweep_points(parse_sweep({"base": "circle", "axes": {key: values}}))


def test_a_point_the_physics_plant_refuses_fails_the_dry_run_before_anything_runs(tmp_path,
                                                                                  capsys):
    f = tiny(tmp_path, TINY.replace('plant = "kinematic"', 'plant = "both"').replace(
        "u1 = [0.5, 0.6]", '"physics.steer_kv" = [6.0, 15.0]'))
    for extra in (["--dry-run"], QUICK):
        assert main([str(f), "--out", str(tmp_path / "o"), "--workers", "1", *extra]) == 2
        err = capsys.readouterr().err
        assert "point #1 (physics.steer_kv=15)" in err and "steering servo unstable" in err
    assert not (tmp_path / "o").exists()


def test_a_point_over_the_memory_limit_fails_the_dry_run(tmp_path, capsys):
    f = tiny(tmp_path, TINY.replace("horizon = 0.5\n", "").replace(
        "u1 = [0.5, 0.6]", "horizon = [1.0, 1e6]"))
    assert main([str(f), "--out", str(tmp_path / "o"), "--dry-run", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "point #1 (horizon=1e+06)" in err and "memory" in err


# --------------------------------------------------------------------------- sizes and counts


@pytest.mark.parametrize("count", [10**9, 2**63 - 1])
def test_a_huge_count_is_refused_before_any_value_is_made(count):
    with pytest.raises(ConfigurationError, match=f"the count {count} is more than"):
        parse_sweep({"base": "circle", "axes": {"u1": {"linspace": [0.1, 1.0, count]}}})
    with pytest.raises(ConfigurationError, match=f"the count {count} is more than"):
        parse_sweep({"base": "circle", "mode": "random", "samples": count,
                     "axes": {"u1": {"range": [0.1, 1.0]}}})


@pytest.mark.parametrize(("doc", "named"), [
    ({"mode": "lhs", "samples": 3, "seed": -1, "axes": {"u1": {"range": [0.1, 1.0]}}},
     "seed = -1 must be an integer >= 0"),
    ({"set": {"base": 1.5}, "axes": {"u1": [0.5, 0.6]}}, "[set]: base is not a scenario key"),
    ({"description": "x" * 100_000, "axes": {"u1": [0.5, 0.6]}}, "at most 2000"),
])
def test_values_that_used_to_crash_or_store_whole_are_named(doc, named):
    with pytest.raises(ConfigurationError) as err:
        parse_sweep({"base": "circle", **doc})
    assert named in str(err.value)


@pytest.mark.parametrize(("content", "named"), [
    (b'name = "caf\xe9"\n', "not UTF-8 text"),
    (b"x = " + b"[" * 200_000 + b"]" * 200_000 + b"\n", "nested too deeply"),
    (b"# padding\n" * 200_000, "larger than"),
    (None, "is a folder"),
])
def test_unreadable_sweep_files_are_one_line_errors(tmp_path, capsys, content, named):
    f = tmp_path / "bad.toml"
    if content is None:
        f.mkdir()
    else:
        f.write_bytes(content)
    assert main([str(f), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert named in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- backends


@pytest.mark.parametrize(("address", "named"), [
    ("127.0.0.1:1", "no Ray cluster answers there"),
    ("localhost", "give HOST:PORT"),
])
def test_an_unreachable_ray_address_fails_fast_and_creates_nothing(tmp_path, capsys, address,
                                                                   named):
    out = tmp_path / "o"
    assert main([str(tiny(tmp_path)), "--out", str(out), "--backend", "ray",
                 "--address", address]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists()


def test_more_workers_than_cores_draws_a_warning(tmp_path, capsys):
    assert main([str(tiny(tmp_path)), "--out", str(tmp_path / "o"), "--backend", "threads",
                 "--workers", "512", "--no-pictures"]) == 0
    assert "--workers 512 is more than the" in capsys.readouterr().err


# --------------------------------------------------------------------------- store faults


def _sweep_folder(path: Path) -> Path:
    path.mkdir()
    (path / MARKER_NAME).write_text(json.dumps({"written_by": "carsim", "sweep": "tiny"}))
    return path


def test_a_damaged_store_is_a_one_line_error(tmp_path, capsys):
    out = _sweep_folder(tmp_path / "o")
    (out / "sweep.sqlite").write_bytes(b"SQLite format 3\0" + b"\xff" * 4000)
    for extra in (QUICK, ["--dry-run"], ["--export", "csv"]):
        assert main([str(tiny(tmp_path)), "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert "sweep.sqlite" in err and len(err.strip().splitlines()) == 1


def test_a_store_of_a_foreign_schema_is_a_one_line_error(tmp_path, capsys):
    out = _sweep_folder(tmp_path / "o")
    with sqlite3.connect(out / "sweep.sqlite") as con:
        con.execute("CREATE TABLE runs (a INTEGER)")
    assert main([str(tiny(tmp_path)), "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err
    assert "the sweep store failed" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("out", ["file", "x" * 256, "deep"])
def test_an_unusable_destination_is_a_one_line_error(tmp_path, capsys, out):
    dest = tmp_path / out
    if out == "file":
        dest.write_text("mine")
    if out == "deep":
        dest = tmp_path.joinpath(*["d" * 250] * 20)  # longer than PATH_MAX
    assert main([str(tiny(tmp_path)), "--out", str(dest), *QUICK]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    if out == "file":
        assert dest.read_text() == "mine"


@pytest.mark.parametrize(("name", "ok"), [("tiny", True), ("other", False)])
def test_a_store_from_before_definitions_is_adopted_by_its_own_sweep_only(tmp_path, name, ok):
    from carsim.sweep.store import SweepStore

    out = _sweep_folder(tmp_path / "o")
    with SweepStore(out / "sweep.sqlite") as st:  # as an earlier carsim left it
        st.set_meta("name", name)
        st.insert({"key": "old", "idx": 0, "status": "ok"})
    assert (main([str(tiny(tmp_path)), "--out", str(out), *QUICK]) == 0) is ok
    assert stored(out / "sweep.sqlite") == (3 if ok else 1)


@pytest.mark.parametrize("scale", [1e3, 2**63 - 1])
def test_a_speed_scale_no_sampled_loop_can_follow_is_refused(scale):
    spec = parse_sweep({"base": "lane_change", "set": {"horizon": 2.0},
                        "axes": {"speed_scale": [1.0, scale]}})
    with pytest.raises(ConfigurationError, match="point #1 .*one wheelbase per control period"):
        sweep_points(spec)


def test_a_full_disk_keeps_the_stored_rows_and_a_rerun_resumes(tmp_path, capsys, monkeypatch):
    import errno

    from carsim.sweep.store import SweepStore

    out = tmp_path / "o"
    f = tiny(tmp_path, TINY.replace("[0.5, 0.6]", "[0.5, 0.6, 0.7]"))
    real_insert = SweepStore.insert
    calls = []

    def insert_until_full(self, row):
        calls.append(row["key"])
        if len(calls) > 1:
            raise sqlite3.OperationalError("database or disk is full")
        return real_insert(self, row)

    with monkeypatch.context() as mp:
        mp.setattr(SweepStore, "insert", insert_until_full)
        assert main([str(f), "--out", str(out), *QUICK]) == 2
    err = capsys.readouterr().err
    assert "database or disk is full" in err and "rerun to resume" in err
    assert len(err.strip().splitlines()) == 1
    assert stored(out / "sweep.sqlite") == 1
    with monkeypatch.context() as mp:
        mp.setattr(SweepStore, "export_csv", lambda *a, **k: (_ for _ in ()).throw(
            OSError(errno.ENOSPC, "No space left on device", str(out / "sweep.csv"))))
        assert main([str(f), "--out", str(out), "--export", "csv"]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert main([str(f), "--out", str(out), *QUICK]) == 0
    assert "3 runs, 1 already stored, 2 run now" in capsys.readouterr().out
