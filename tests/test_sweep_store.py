"""The results store: one row per key, new columns as they appear, CSV export."""

from __future__ import annotations

import csv
import sqlite3

from carsim.sweep.store import SweepStore


def test_rows_are_keyed_and_columns_grow(tmp_path):
    with SweepStore(tmp_path / "s.sqlite") as st:
        assert st.insert({"key": "a", "idx": 0, "status": "ok", "u1": 0.5,
                          "max_trajectory_distance": 1e-3})
        assert not st.insert({"key": "a", "idx": 0, "status": "failed"})  # stored already
        assert st.insert({"key": "b", "idx": 1, "status": "failed", "u1": 0.6,
                          "error_class": "ControllerSingularityError", "noise": [1.0, 2.0],
                          "slip_ratio": float("nan")})
        assert st.keys() == {"a", "b"}
        rows = st.rows()
        assert [r["key"] for r in rows] == ["a", "b"]
        assert rows[0]["status"] == "ok"  # the second insert of "a" changed nothing
        assert rows[1]["noise"] == "[1.0,2.0]" and rows[1]["slip_ratio"] is None
        assert rows[1]["max_trajectory_distance"] is None
        n = st.export_csv(tmp_path / "s.csv")
        assert st.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"  # while it runs
    assert n == 2
    with (tmp_path / "s.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert table[0]["u1"] == "0.5" and table[1]["error_class"] == "ControllerSingularityError"
    db = sqlite3.connect(tmp_path / "s.sqlite")  # closed: readable without -wal/-shm files
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"


def test_report_rows_keep_what_the_pictures_read_and_drop_the_rest(tmp_path):
    import json

    m = 0.6981317007977318  # 40 degrees: 16 digits, which SQLite's own REAL text would round
    full = json.dumps({"params": {"M": m, "L": 0.256}, "tolerances": {"max_error": 0.1},
                       "horizon": 10.0})
    with SweepStore(tmp_path / "s.sqlite") as st:
        st.insert({"key": "a", "idx": 0, "status": "ok", "scenario_json": full,
                   "metrics_json": "{}", "params_json": '{"u1":0.5}', "u1": 0.5})
        st.insert({"key": "b", "idx": 1, "status": "ok", "scenario_json": '{"params":{}}',
                   "metrics_json": "{}", "params_json": '{"u1":0.6}', "u1": 0.6})
        st.insert({"key": "c", "idx": 2, "status": "ok"})
        rows = st.report_rows(["a", "b"])
        assert [r["key"] for r in st.report_rows()] == ["a", "b", "c"]
    assert [r["key"] for r in rows] == ["a", "b"]
    assert "metrics_json" not in rows[0] and rows[0]["params_json"] == '{"u1":0.5}'
    assert json.loads(rows[0]["scenario_json"]) == {"params": {"M": m},
                                                   "tolerances": {"max_error": 0.1}}
    assert json.loads(rows[1]["scenario_json"]) == {"params": {"M": None}, "tolerances": {}}


def test_point_keys_are_remembered_under_their_digest(tmp_path):
    with SweepStore(tmp_path / "s.sqlite") as st:
        assert st.point_keys("d1") is None
        st.set_point_keys("d1", ["a", "b"])
        assert st.point_keys("d1") == ["a", "b"] and st.point_keys("d2") is None
        st.set_point_keys("d2", ["c"])
        assert st.point_keys("d1") is None and st.point_keys("d2") == ["c"]


def test_export_is_byte_for_byte_what_csv_writes(tmp_path):
    rows = [{"key": "a", "idx": 0, "status": "ok", "u1": 0.1 + 0.2, "n": 3,
             "scenario_json": '{"name":"x","v":[1,2]}', "note": "plain"},
            {"key": "b", "idx": 1, "status": "failed", "u1": None, "n": None,
             "scenario_json": "{}", "note": 'with, comma "quoted"\r\nand lines\n'},
            {"key": "c", "idx": 2, "status": "ok", "u1": 1e-300, "n": -7,
             "scenario_json": None, "note": ""}]
    with SweepStore(tmp_path / "s.sqlite") as st:
        for r in rows:
            st.insert(r)
        assert st.export_csv(tmp_path / "all.csv") == 3
        assert st.export_csv(tmp_path / "two.csv", ["c", "a"]) == 2
        cols = st.columns()
        table = [list(r) for r in st.db.execute("SELECT * FROM runs ORDER BY idx")]
    for name, keep in (("all.csv", {"a", "b", "c"}), ("two.csv", {"a", "c"})):
        with (tmp_path / f"ref_{name}").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            w.writerows(["" if v is None else v for v in r] for r in table if r[0] in keep)
        assert (tmp_path / name).read_bytes() == (tmp_path / f"ref_{name}").read_bytes()
