"""Report destinations: carsim replaces only folders it wrote, one run at a time.

The rules (the README's "report folder rules"):

* Every report folder carries a marker file, :data:`MARKER_NAME`, that identifies it as
  carsim's. carsim replaces such a folder whole (atomically: the new report is written into
  a temporary sibling ``.NAME.tmp-*`` which is then renamed into place), and says so.
* An existing file, or a non-empty folder without the marker, is refused (another
  ``--out``, or ``--force`` to replace it anyway). The folder you are working in (or one of
  its parents), the home folder and the filesystem root are refused even with ``force``.
* A run holds a lock (``.NAME.lock`` beside the folder, an ``flock`` the kernel drops when
  the process dies) from before the simulation until the report is in place; a second run
  into the same folder fails at once.
* Under that lock, temporary folders ``.NAME.tmp-*`` / ``.NAME.old-*`` left by a killed
  run are removed: no live run can own them, and they are never taken for reports.
* Write permission and free space are checked before the simulation: the temporary folder
  is created then, so a destination that cannot be written fails in the first second.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from carsim.atomic import default_mode
from carsim.errors import ConfigurationError
from carsim.version import __version__

#: File that marks a folder as a carsim report (JSON: writer and version).
MARKER_NAME = ".carsim-report"
#: Folder, relative to the working directory, that holds reports unless --out is given.
RENDERS_DIRNAME = "renders"
#: Free space kept on top of the report's estimated size [bytes]: a nearly full disk breaks
#: more than this report.
FREE_SPACE_MARGIN = 64 * 1024**2
#: Longest scenario name [bytes of UTF-8]: it becomes a folder name, and ``.NAME.tmp-*``
#: must stay within the 255-byte limit of common filesystems.
MAX_NAME_BYTES = 200


class OutputError(ConfigurationError):
    """A report destination is refused; the message says how to proceed."""


class DestinationBusyError(OutputError):
    """Another running carsim holds the lock of the destination."""


def check_report_name(name: object, what: str = "scenario name") -> str:
    """Validate a name that becomes a report folder name; return it.

    Raises
    ------
    ConfigurationError
        Empty, too long, a path (``/``, ``\\``), hidden or ``..`` (leading dot), or
        control characters.
    """
    if not isinstance(name, str) or not name.strip():
        raise ConfigurationError(f"{what} {name!r} must be a non-empty string")
    if len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        raise ConfigurationError(
            f"{what} is {len(name.encode('utf-8', 'surrogatepass'))} bytes long; at most"
            f" {MAX_NAME_BYTES} (it names the report folder)")
    if "/" in name or "\\" in name or name.startswith(".") or not name.isprintable():
        raise ConfigurationError(
            f"{what} {name!r} must be a plain folder name: no path separators (/ \\), no"
            " leading dot (. or ..), no control characters; choose the destination with"
            " --out instead")
    return name


def default_destination(name: str) -> Path:
    """``renders/<name>`` under the current working directory."""
    return Path.cwd() / RENDERS_DIRNAME / check_report_name(name)


def marker_text(scenario: str, kind: str = "scenario") -> str:
    """Content of the marker file of a report of ``scenario`` (``kind="sweep"``: of a sweep)."""
    return json.dumps({"written_by": "carsim", "carsim_version": __version__,
                       kind: scenario}) + "\n"


def is_report_folder(path: Path) -> bool:
    """Whether ``path`` is a folder carrying carsim's marker."""
    marker = path / MARKER_NAME
    if path.is_symlink() or not path.is_dir() or not marker.is_file():
        return False
    try:
        doc = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("written_by") == "carsim"


def _listing(path: Path) -> frozenset[str]:
    """Everything in ``path`` (relative): files, empty folders as ``"name/"``, symbolic links
    as ``"name@"`` (never followed: replacing the folder removes the link, not its target)."""
    out: set[str] = set()
    for root, dirs, files in os.walk(path):
        here = Path(root)
        for d in list(dirs):
            if (here / d).is_symlink():
                out.add(f"{(here / d).relative_to(path)}@")
                dirs.remove(d)
        for f in files:
            p = here / f
            if here == path and f == MARKER_NAME:
                continue
            out.add(f"{p.relative_to(path)}{'@' if p.is_symlink() else ''}")
        if here != path and not dirs and not files:
            out.add(f"{here.relative_to(path)}/")
    return frozenset(out)


#: Longest file name and path the filesystem takes [bytes] (POSIX NAME_MAX, PATH_MAX); a
#: name its folder also holds with a temporary prefix and suffix must fit too.
NAME_MAX, PATH_MAX = 255, 4096
#: Room a report's temporary sibling (``.NAME.tmp-XXXXXXXX``) and lock (``.NAME.lock``) take.
_TMP_ROOM = 16


def check_path_length(path: Path) -> None:
    """Refuse a path the filesystem would refuse (a name over NAME_MAX with the report's
    temporary names, a path over PATH_MAX), in one line, before anything is created."""
    text = os.fsencode(str(path))
    longest = max((len(os.fsencode(part)) for part in path.parts), default=0)
    if longest + _TMP_ROOM > NAME_MAX:
        what = f"a folder name of {longest} bytes (at most {NAME_MAX - _TMP_ROOM})"
    elif len(text) + _TMP_ROOM > PATH_MAX:
        what = f"a path of {len(text)} bytes (at most {PATH_MAX - _TMP_ROOM})"
    else:
        return
    raise OutputError(f"--out {str(path)[:60]}…: {what} is longer than the filesystem takes;"
                      " choose a shorter --out")


def protected_reason(path: Path) -> str | None:
    """Why ``path`` may never be replaced, or None."""
    cwd = Path.cwd().resolve()
    real = path.resolve()
    if real == Path(real.anchor):
        return "it is the filesystem root"
    if real == cwd or real in cwd.parents:
        return "it is the working directory or contains it"
    home = Path.home().resolve()
    if real == home or real in home.parents:
        return "it is the home folder or contains it"
    return None


@dataclass(frozen=True)
class Replacement:
    """What replacing a previous report changed.

    Attributes
    ----------
    path : Path
        The report folder.
    previous : frozenset of str
        Files of the previous report (relative paths), empty if there was none.
    written : frozenset of str
        Files of the new report.
    kind : {"new", "report", "forced"}
        Nothing was there, a carsim report was replaced, or ``--force`` replaced something
        that was not a report.
    """

    path: Path
    previous: frozenset[str]
    written: frozenset[str]
    kind: str

    @property
    def dropped(self) -> list[str]:
        """Files of the previous report that the new one does not have."""
        return sorted(self.previous - self.written)

    def describe(self) -> str:
        """One console line, or "" for a new folder."""
        if self.kind == "new":
            return ""
        what = ("the previous report" if self.kind == "report"
                else "a folder carsim did not write (--force)")
        text = f"replaced {what} in {self.path}"
        if self.dropped:
            text += f"; gone with it (this run did not write them): {', '.join(self.dropped)}"
        return text


@dataclass
class Destination:
    """A claimed report folder: locked, checked, with its temporary folder made.

    Use :func:`claim` to get one, as a context manager; :meth:`commit` puts the new report
    in place. Leaving the context without a commit removes the temporary folder, and the
    destination is as it was.
    """

    path: Path
    tmp: Path
    kind: str
    previous: frozenset[str]
    stale_removed: list[Path] = field(default_factory=list)
    _lock_fd: int | None = None
    _lock_path: Path | None = None
    committed: Replacement | None = None

    def commit(self) -> Replacement:
        """Replace the destination with the temporary folder (an atomic rename)."""
        written = _listing(self.tmp)
        out = self.path
        if out.exists() or out.is_symlink():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(self.tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.tmp, out)
        self.committed = Replacement(out, self.previous, written, self.kind)
        return self.committed

    def close(self) -> None:
        """Remove an uncommitted temporary folder and release the lock."""
        if self.committed is None:
            shutil.rmtree(self.tmp, ignore_errors=True)
        if self._lock_fd is not None:
            try:
                if self._lock_path is not None:
                    self._lock_path.unlink(missing_ok=True)  # still ours: we hold the lock
            finally:
                os.close(self._lock_fd)
                self._lock_fd = None

    def __enter__(self) -> Destination:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lock(parent: Path, name: str, path: Path) -> tuple[int, Path]:
    """Take the exclusive lock of report folder ``name`` in ``parent``."""
    lock_path = parent / f".{name}.lock"
    while True:
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, default_mode())
        except OSError as exc:
            raise OutputError(f"cannot create the lock file {lock_path}: {exc.strerror};"
                              " choose another --out") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip()
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                who = f" (pid {holder})" if holder.isdigit() else ""
                raise DestinationBusyError(
                    f"another carsim run{who} is writing the report {path}; wait for it to"
                    " finish or choose another --out") from None
            raise OutputError(f"cannot lock {lock_path}: {exc.strerror}") from None
        # The holder before us may have removed the file after we opened it: then our lock
        # is on a name nobody else sees; take it again on the current file.
        try:
            same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd, lock_path
        os.close(fd)


@contextlib.contextmanager
def folder_lock(path: Path) -> Iterator[None]:
    """Hold the lock of the folder ``path`` (``.NAME.lock`` beside it) for the block.

    Raises
    ------
    DestinationBusyError
        Another carsim holds it.
    """
    fd, lock_path = _lock(path.parent, path.name, path)
    try:
        yield
    finally:
        lock_path.unlink(missing_ok=True)  # still ours: we hold the lock
        os.close(fd)


def _remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove ``.NAME.tmp-*`` / ``.NAME.old-*`` folders (call with the lock held)."""
    removed = []
    for entry in parent.iterdir():
        n = entry.name
        if not (n.startswith((f".{name}.tmp-", f".{name}.old-"))):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


def claim(path: str | os.PathLike[str], scenario: str, *, force: bool = False,
          needed_bytes: int = 0) -> Destination:
    """Claim ``path`` as the report folder of a run of ``scenario``, before the run.

    Parameters
    ----------
    path : path
        The report folder.
    scenario : str
        Scenario name, written into the marker.
    force : bool
        Replace an existing file or non-report folder too (never a protected one).
    needed_bytes : int
        Estimated size of the report [bytes], checked against the free space.

    Returns
    -------
    Destination
        Locked, with its temporary folder (marker inside) created.

    Raises
    ------
    OutputError
        The destination is refused, not writable or too full; the message says what to do.
    DestinationBusyError
        Another run holds it.
    """
    out = Path(os.path.abspath(path))
    name = out.name
    check_path_length(out)
    reason = protected_reason(out)
    if reason is not None:
        raise OutputError(f"refusing to write a report into {out}: {reason}; give --out a"
                          " new folder, e.g. --out renders/my_run")
    if out.is_symlink():
        raise OutputError(f"{out} is a symbolic link; give the folder it points to, or another"
                          " --out")
    if out.is_dir() and os.path.ismount(out):
        raise OutputError(f"{out} is a mount point: a report replaces its folder by renaming,"
                          " which a mount point cannot be; give --out a folder inside it")
    parent = out.parent
    created = [p for p in (parent, *parent.parents) if not p.exists()]
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {parent}: {exc.strerror}; choose another"
                          " --out") from None
    if not parent.is_dir():
        raise OutputError(f"{parent} is not a folder; choose another --out")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write into {parent} (permission denied); choose another"
                          " --out")
    fd, lock_path = _lock(parent, name, out)
    try:
        stale = _remove_stale(parent, name)
        kind, previous = "new", frozenset[str]()
        if out.exists():
            if is_report_folder(out):
                kind, previous = "report", _listing(out)
            elif out.is_dir() and not any(out.iterdir()):
                kind = "new"
            elif not force:
                what = "a file" if not out.is_dir() else "a non-empty folder"
                raise OutputError(
                    f"{out} is {what} that carsim did not write (no {MARKER_NAME} marker);"
                    " carsim replaces only its own report folders. Choose another --out, or"
                    " pass --force to replace it")
            else:
                kind, previous = "forced", (_listing(out) if out.is_dir() else
                                            frozenset({out.name}))
        free = shutil.disk_usage(parent).free
        if free < needed_bytes + FREE_SPACE_MARGIN:
            raise OutputError(
                f"not enough free space in {parent}: {free / 1e6:.0f} MB free, the report"
                f" needs about {needed_bytes / 1e6:.0f} MB plus {FREE_SPACE_MARGIN / 1e6:.0f} MB"
                " to spare; free some space or choose another --out")
        tmp: Path | None = None
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=parent))
            os.chmod(tmp, default_mode(directory=True))
            (tmp / MARKER_NAME).write_text(marker_text(scenario), encoding="utf-8")
        except OSError as exc:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            raise OutputError(f"cannot write into {parent}: {exc.strerror}; choose another"
                              " --out") from None
    except BaseException:
        lock_path.unlink(missing_ok=True)
        os.close(fd)
        _remove_empty(created)
        raise
    return Destination(out, tmp, kind, previous, stale, fd, lock_path)


def _remove_empty(created: list[Path]) -> None:
    """Remove the folders a refused claim created (deepest first), as long as empty."""
    for folder in created:
        try:
            folder.rmdir()
        except OSError:
            return
