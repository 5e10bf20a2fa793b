"""What the end-to-end sweep tests share: writing a sweep file, reading a store's rows."""

from __future__ import annotations

from pathlib import Path

from carsim.sweep.store import NONDETERMINISTIC, SweepStore

#: Longest wait for a killed sweep's first rows or for a subprocess to finish [s].
SUBPROCESS_TIMEOUT = 240.0


def write(path: Path, text: str) -> Path:
    """``text`` written to ``path``; the path."""
    path.write_text(text)
    return path


def table(db: Path) -> list[dict]:
    """The store's rows without their run-to-run varying columns (run times)."""
    with SweepStore(db) as st:
        return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC} for r in st.rows()]
