"""The output folder of a sweep, under the report folder rules of :mod:`carsim.outputs`.

A sweep folder holds a store that grows run by run (resumable), so it is written in place,
not replaced whole as a run report is. What carries over from run reports:

* the folder carries carsim's marker (:data:`~carsim.outputs.MARKER_NAME`, naming the sweep);
  a folder with the marker of a sweep is carsim's and is added to;
* a file, a non-empty folder without the marker, or a run report, is refused; ``--force``
  replaces it (its files are listed as they go); the working directory, one of its parents,
  the home folder and the filesystem root are refused even with ``--force``;
* one writer at a time: the folder's lock (:func:`~carsim.outputs.folder_lock`) is held from
  before the store is opened until the pictures are written; a second sweep into the same
  folder fails at once.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from carsim.outputs import (
    MARKER_NAME,
    OutputError,
    Replacement,
    folder_lock,
    marker_text,
    protected_reason,
)

#: Name of a sweep's results store inside its folder.
STORE_NAME = "sweep.sqlite"


def _marker(path: Path) -> dict[str, object] | None:
    """The marker of ``path`` as a dict, or None if it has no carsim marker."""
    try:
        doc = json.loads((path / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("written_by") == "carsim" else None


@dataclass(frozen=True)
class FolderState:
    """What is at a sweep's destination now.

    Attributes
    ----------
    path : Path
        The folder (absolute).
    kind : {"new", "sweep", "foreign"}
        Nothing (or an empty folder), a sweep folder of carsim's, or something carsim did
        not write as a sweep folder (``why`` says what).
    why : str
        For ``"foreign"``: what the destination is.
    """

    path: Path
    kind: str
    why: str = ""

    def refusal(self) -> OutputError:
        """The error for writing into a foreign destination without ``--force``."""
        return OutputError(
            f"{self.path} is {self.why}; carsim writes sweeps only into new folders or its"
            f" own sweep folders (with the {MARKER_NAME} marker of a sweep). Choose another"
            " --out, or pass --force to replace it")


def inspect(path: str | os.PathLike[str]) -> FolderState:
    """Classify a sweep's destination without changing anything.

    Raises
    ------
    OutputError
        A protected folder (even ``--force`` cannot replace it) or a symbolic link.
    """
    out = Path(os.path.abspath(path))
    reason = protected_reason(out)
    if reason is not None:
        raise OutputError(f"refusing to write a sweep into {out}: {reason}; give --out a new"
                          " folder, e.g. --out renders/sweeps/my_sweep")
    if out.is_symlink():
        raise OutputError(f"{out} is a symbolic link; give the folder it points to, or another"
                          " --out")
    if not out.exists():
        return FolderState(out, "new")
    if not out.is_dir():
        return FolderState(out, "foreign", "a file")
    marker = _marker(out)
    if marker is not None and "sweep" in marker:
        return FolderState(out, "sweep")
    if marker is not None:
        return FolderState(out, "foreign", "a run report, not a sweep folder")
    if not any(out.iterdir()):
        return FolderState(out, "new")
    why = f"a non-empty folder that carsim did not write (no {MARKER_NAME} marker)"
    if (out / STORE_NAME).is_file():  # a sweep folder of a carsim from before the marker?
        why += (f"; if it is a sweep folder of an earlier carsim, keep its store by marking it:"
                f" echo '{{\"written_by\": \"carsim\", \"sweep\": \"NAME\"}}' >"
                f" {out / MARKER_NAME}")
    return FolderState(out, "foreign", why)


def _files(path: Path) -> frozenset[str]:
    if not path.is_dir():
        return frozenset({path.name})
    return frozenset(str(p.relative_to(path)) for p in path.rglob("*")
                     if p.name != MARKER_NAME and (p.is_file() or p.is_symlink()
                                                   or not any(p.iterdir())))


@contextlib.contextmanager
def claim_sweep_folder(path: str | os.PathLike[str], name: str, *,
                       force: bool = False) -> Iterator[tuple[Path, Replacement | None]]:
    """Lock and prepare the folder of sweep ``name`` for writing; yield it.

    Yields ``(folder, replaced)``: ``replaced`` describes what ``--force`` removed (None if
    nothing was). The lock is held until the block ends.

    Raises
    ------
    OutputError
        Protected, a symbolic link, foreign without ``force``, or not writable.
    DestinationBusyError
        Another carsim is writing this folder.
    """
    out = inspect(path).path
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {out.parent}: {exc.strerror}; choose"
                          " another --out") from None
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write into {out.parent} (permission denied); choose another"
                          " --out")
    with folder_lock(out):
        state = inspect(out)  # again, under the lock
        replaced = None
        if state.kind == "foreign":
            if not force:
                raise state.refusal()
            gone = _files(out)
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            shutil.rmtree(old, ignore_errors=True)
            replaced = Replacement(out, gone, frozenset(), "forced")
        try:
            out.mkdir(exist_ok=True)
            if state.kind != "sweep":
                (out / MARKER_NAME).write_text(marker_text(name, "sweep"), encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write into {out}: {exc.strerror}; choose another"
                              " --out") from None
        yield out, replaced
