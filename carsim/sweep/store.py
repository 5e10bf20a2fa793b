"""The results store of a sweep: one SQLite database (WAL), one row per run.

Table ``runs``: fixed columns (key, index, status and error fields, outcomes, versions,
wall time, canonical JSON of the parameters, the scenario and the metrics), one column per
swept parameter (named by its key, e.g. ``physics.latency``) and one per metric or derived
number, added as they first appear. Each row is committed on its own, so a killed driver
loses only the runs in flight, never a stored row; the primary key (a hash of the resolved
scenario, the plants and the versions) makes a second insert of the same run a no-op.
Only the driver process writes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from carsim.atomic import atomic_path
from carsim.errors import ConfigurationError

#: Columns every row has, in table order (params and metrics follow).
FIXED = ("key", "idx", "name", "status", "error_class", "error_cause", "error_time",
         "error_plant", "error_message", "failed_checks", "plant", "wall_time",
         "carsim_version", "mujoco_version", "params_json", "scenario_json", "metrics_json")
#: Columns that differ between two runs of the same scenario.
NONDETERMINISTIC = ("wall_time", "cpu_time")
#: Keys per query of :meth:`SweepStore.rows_by_keys` (below SQLite's 999 host parameters).
_CHUNK = 500
#: Columns :meth:`SweepStore.report_rows` leaves out: the pictures and the summary read
#: neither (they are most of a row's size).
REPORT_DROPPED = ("metrics_json",)
#: The part of a row's ``scenario_json`` the pictures and the summary read, cut out by
#: SQLite (``->`` keeps the numbers' text, so they read back exactly): the steering limit
#: ``params.M`` and the tolerances.
REPORT_SCENARIO_SQL = ("""'{"params":{"M":' || coalesce(scenario_json -> '$.params.M', 'null')"""
                       """ || '},"tolerances":' || coalesce(scenario_json -> '$.tolerances',"""
                       """ '{}') || '}'""")
#: Meta entry of the keys of a sweep's points (:meth:`SweepStore.set_point_keys`).
POINT_KEYS = "point_keys"


def _quote(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _sql_type(value: Any) -> str:
    if isinstance(value, bool | int):
        return "INTEGER"
    if isinstance(value, float):
        return "REAL"
    return "TEXT"


def _cell(value: Any) -> Any:
    """A Python value as SQLite stores it (lists as JSON text, non-finite floats as NULL)."""
    if type(value) is float:  # the common case first
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple | dict):
        return json.dumps(value, separators=(",", ":"))
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: One column as :func:`csv.writer` writes it (default dialect), formatted by SQLite: NULL as
#: an empty field, a text quoted when it holds a comma, a quote or a line break (its quotes
#: doubled), anything else as it is (Python's ``str`` of the number then matches ``csv``'s).
_CSV_SQL = ("CASE typeof({c}) WHEN 'null' THEN '' WHEN 'text' THEN CASE WHEN instr({c}, '\"')"
            " OR instr({c}, ',') OR instr({c}, char(13)) OR instr({c}, char(10))"
            " THEN '\"' || replace({c}, '\"', '\"\"') || '\"' ELSE {c} END ELSE {c} END")


def _csv_line(cells: Sequence[Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow(cells)
    return buf.getvalue()


class ReportRow(Mapping[str, Any]):
    """One row of :meth:`SweepStore.report_rows`: a read-only mapping over a tuple, the
    column names shared by every row of the read (a dict per row costs twice the memory)."""

    __slots__ = ("_at", "_values")

    def __init__(self, at: dict[str, int], values: tuple[Any, ...]) -> None:
        self._at = at
        self._values = values

    def __getitem__(self, name: str) -> Any:
        return self._values[self._at[name]]

    def get(self, name: str, default: Any = None) -> Any:
        i = self._at.get(name)
        return default if i is None else self._values[i]

    def __contains__(self, name: object) -> bool:
        return name in self._at

    def __iter__(self) -> Iterator[str]:
        return iter(self._at)

    def __len__(self) -> int:
        return len(self._at)

    def __repr__(self) -> str:
        return f"ReportRow({dict(self)!r})"


class SweepStore:
    """A sweep's SQLite database.

    Parameters
    ----------
    path : str or Path
        Database file; created (with its folder) if missing, unless ``readonly``.
    readonly : bool
        Open an existing store for reading only (``--dry-run``, ``--export``): nothing is
        created or written, and no write access is needed.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if readonly:
            self._open_readonly()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")  # durable across a killed process
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (k TEXT PRIMARY KEY, v TEXT)")
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS runs (key TEXT PRIMARY KEY, idx INTEGER, name TEXT,"
                " status TEXT NOT NULL, error_class TEXT, error_cause TEXT, error_time REAL,"
                " error_plant TEXT, error_message TEXT, failed_checks TEXT, plant TEXT,"
                " wall_time REAL, carsim_version TEXT, mujoco_version TEXT,"
                " params_json TEXT, scenario_json TEXT, metrics_json TEXT)")
        except sqlite3.DatabaseError as exc:
            raise ConfigurationError(
                f"{self.path}: not a usable sweep database ({exc}); move it away to start"
                " afresh") from None
        self._columns = self._read_columns()
        self._insert_sql: dict[tuple[str, ...], str] = {}

    def _open_readonly(self) -> None:
        if not self.path.is_file():
            raise ConfigurationError(f"{self.path}: no sweep store there; run the sweep first")
        try:
            self.db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True,
                                      isolation_level=None, timeout=30.0)
            tables = {r[0] for r in self.db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as exc:
            raise ConfigurationError(
                f"{self.path}: not a readable sweep database ({exc})") from None
        if not {"meta", "runs"} <= tables:
            self.db.close()
            raise ConfigurationError(f"{self.path}: not a sweep database (no meta and runs"
                                     " tables); give the folder of a sweep with --out")
        self._columns = self._read_columns()
        self._insert_sql = {}

    def _read_columns(self) -> set[str]:
        return {r[1] for r in self.db.execute("PRAGMA table_info(runs)")}

    def close(self) -> None:
        """Close; a writer leaves the file out of WAL mode, so that reading it (``--dry-run``,
        ``--export``, a read-only copy) needs no ``-wal``/``-shm`` files and no write access."""
        if not self.readonly:
            with contextlib.suppress(sqlite3.OperationalError):  # a reader has it open
                self.db.execute("PRAGMA journal_mode=DELETE")
        self.db.close()

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- meta

    def set_meta(self, key: str, value: str) -> None:
        self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def meta(self, key: str) -> str | None:
        r = self.db.execute("SELECT v FROM meta WHERE k = ?", (key,)).fetchone()
        return None if r is None else r[0]

    def check_owner(self, definition: dict[str, Any], *, append: bool = False) -> None:
        """Refuse a store written by another sweep definition, unless ``append``.

        ``definition``: what makes two sweeps the same one (its name and what its rows mean;
        see :func:`carsim.sweep.command.definition`). A new store takes ``definition`` as
        its own; a store of another definition is refused (the message names the keys that
        differ) unless ``append``, which keeps the store's own definition.
        """
        text = self.meta("definition")
        if text is None:
            # Rows from before definitions were recorded: the sweep of the same name adopts
            # them; another needs --append.
            name = self.meta("name")
            if self.keys() and name != definition.get("name") and not append:
                raise ConfigurationError(
                    f"{self.path} holds {len(self.keys())} runs of the sweep {name!r}, not"
                    f" {definition.get('name')!r}; choose another --out, or pass --append to"
                    " add these runs to it")
            if not self.readonly:
                self.set_meta("definition", json.dumps(definition, sort_keys=True))
            return
        theirs = json.loads(text)
        differ = sorted(k for k in {*theirs, *definition}
                        if theirs.get(k) != definition.get(k))
        if differ and not append:
            shown = "; ".join(f"{k}: {theirs.get(k)!r} there, {definition.get(k)!r} here"
                              for k in differ)
            raise ConfigurationError(
                f"{self.path} belongs to another sweep definition ({shown}); choose another"
                " --out, or pass --append to add these runs to that store")

    def set_boundary(self, doc: dict[str, Any]) -> None:
        """Store a boundary search's result (:func:`carsim.sweep.boundary.result_doc`)."""
        self.set_meta("boundary", json.dumps(doc, sort_keys=True, separators=(",", ":")))

    def boundary(self) -> dict[str, Any] | None:
        """The stored boundary of a boundary sweep, or None."""
        text = self.meta("boundary")
        return None if text is None else json.loads(text)

    # -- rows

    def keys(self) -> set[str]:
        """Keys of every stored run."""
        return {r[0] for r in self.db.execute("SELECT key FROM runs")}

    def insert(self, row: dict[str, Any]) -> bool:
        """Store one run (one transaction); False if its key was stored already."""
        names = tuple(row)
        sql = self._insert_sql.get(names)
        if sql is None:  # a new set of columns: add those missing, build its statement
            for name, value in row.items():
                if name not in self._columns:
                    self.db.execute(
                        f"ALTER TABLE runs ADD COLUMN {_quote(name)} {_sql_type(value)}")
                    self._columns.add(name)
            sql = (f"INSERT OR IGNORE INTO runs ({', '.join(map(_quote, names))})"
                   f" VALUES ({', '.join('?' * len(names))})")
            self._insert_sql[names] = sql
        cur = self.db.execute(sql, [_cell(v) for v in row.values()])
        return cur.rowcount == 1

    def columns(self) -> list[str]:
        """Column names in table order."""
        return [r[1] for r in self.db.execute("PRAGMA table_info(runs)")]

    def rows(self, keys: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Stored rows as dicts, by sweep index (only ``keys`` if given)."""
        cur = self.db.execute("SELECT * FROM runs ORDER BY idx, key")
        names = [d[0] for d in cur.description]
        if keys is None:
            return [dict(zip(names, r, strict=True)) for r in cur]
        wanted = set(keys)
        at = names.index("key")
        return [dict(zip(names, r, strict=True)) for r in cur if r[at] in wanted]

    def report_rows(self, keys: Iterable[str] | None = None) -> list[ReportRow]:
        """The rows as :meth:`rows` (read-only mappings), cut to what the pictures and the
        summary read.

        Without :data:`REPORT_DROPPED`, and ``scenario_json`` holds only the steering limit
        and the tolerances (:data:`REPORT_SCENARIO_SQL`); the rows share their column
        names, and equal texts (statuses, outcomes, versions) are one object: a 100 000-row
        sweep's rows take a fraction of the memory of :meth:`rows`.
        """
        names = [c for c in self.columns() if c not in REPORT_DROPPED]
        cols = ", ".join(REPORT_SCENARIO_SQL + " AS scenario_json" if c == "scenario_json"
                         else _quote(c) for c in names)
        cur = self.db.execute(f"SELECT {cols} FROM runs ORDER BY idx, key")
        at = {name: i for i, name in enumerate(names)}
        wanted = None if keys is None else set(keys)
        key_at = at["key"]
        texts: dict[str, str] = {}
        text_columns = {r[1] for r in self.db.execute("PRAGMA table_info(runs)")
                        if r[2] == "TEXT"}
        shared = [at[c] for c in names if c in text_columns  # repeated texts: one object
                  and c not in ("key", "name", "params_json", "scenario_json")]
        out: list[ReportRow] = []
        for r in cur:
            if wanted is not None and r[key_at] not in wanted:
                continue
            values = list(r)
            for i in shared:
                v = values[i]
                if type(v) is str:
                    values[i] = texts.setdefault(v, v)
            out.append(ReportRow(at, tuple(values)))
        return out

    def set_point_keys(self, digest: str, keys: Sequence[str]) -> None:
        """Remember the keys of a sweep's points under ``digest`` (what they were computed
        from: :func:`carsim.sweep.command.points_digest`); replaces what was there."""
        self.set_meta(POINT_KEYS, json.dumps({"digest": digest, "keys": list(keys)},
                                             separators=(",", ":")))

    def point_keys(self, digest: str) -> list[str] | None:
        """The keys remembered under ``digest`` by :meth:`set_point_keys`, or None."""
        text = self.meta(POINT_KEYS)
        if text is None:
            return None
        doc = json.loads(text)
        return list(doc["keys"]) if doc.get("digest") == digest else None

    def rows_by_keys(self, keys: Sequence[str]) -> list[dict[str, Any]]:
        """The stored rows of ``keys`` (those stored), in no particular order."""
        out: list[dict[str, Any]] = []
        keys = list(keys)
        for start in range(0, len(keys), _CHUNK):
            part = keys[start:start + _CHUNK]
            cur = self.db.execute(f"SELECT * FROM runs WHERE key IN ({', '.join('?' * len(part))})",
                                  part)
            names = [d[0] for d in cur.description]
            out += [dict(zip(names, r, strict=True)) for r in cur]
        return out

    def export_csv(self, path: str | Path, keys: Sequence[str] | None = None) -> int:
        """Write the table (all columns, by index) to ``path`` atomically; rows written.

        Byte for byte what :func:`csv.writer` writes (checked on the first row; the whole
        file by it should a row differ there), streamed from the cursor, the quoting done by
        SQLite (:data:`_CSV_SQL`): the scenario texts, full of quotes, are most of a row.
        """
        cols = self.columns()
        fields = ", ".join(_CSV_SQL.format(c=_quote(c)) for c in cols)
        wanted = None if keys is None else set(keys)
        n = 0
        with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
            fh.write(_csv_line(cols))
            cur = self.db.execute(f"SELECT key, {fields} FROM runs ORDER BY idx, key")
            for r in cur:
                if wanted is not None and r[0] not in wanted:
                    continue
                line = ",".join(map(str, r[1:])) + "\r\n"
                if n == 0 and line != self._csv_row(r[0]):  # this csv quotes otherwise
                    cur.close()
                    fh.seek(0)
                    fh.truncate()
                    return self._export_csv_module(fh, cols, wanted)
                fh.write(line)
                n += 1
        return n

    def _csv_row(self, key: str) -> str:
        """The row of ``key`` as :func:`csv.writer` writes it."""
        row = self.db.execute("SELECT * FROM runs WHERE key = ?", (key,)).fetchone()
        return _csv_line(["" if v is None else v for v in row])

    def _export_csv_module(self, fh: TextIO, cols: list[str], wanted: set[str] | None) -> int:
        """:meth:`export_csv` through :func:`csv.writer`, row by row."""
        w = csv.writer(fh)
        w.writerow(cols)
        cur = self.db.execute("SELECT * FROM runs ORDER BY idx, key")
        at = cols.index("key")
        n = 0
        for r in cur:
            if wanted is None or r[at] in wanted:
                w.writerow(["" if v is None else v for v in r])
                n += 1
        return n
