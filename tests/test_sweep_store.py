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
