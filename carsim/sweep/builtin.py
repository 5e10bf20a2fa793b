"""The built-in sweeps: TOML files shipped in the package (``carsim/sweeps/*.toml``).

A sweep is named like a scenario: ``carsim sweep control_rate`` runs the built-in
``control_rate``, ``carsim sweep my.toml`` a file. Scenario files a built-in sweep uses
as its base live beside it (``carsim/sweeps/bases/``), found relative to the sweep file.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from carsim.errors import ConfigurationError

#: Folder of the built-in sweep files (package data, installed with carsim).
SWEEPS_DIR = Path(__file__).resolve().parent.parent / "sweeps"


def builtin_sweeps() -> dict[str, Path]:
    """The built-in sweeps by name (the file's stem), in name order."""
    return {p.stem: p for p in sorted(SWEEPS_DIR.glob("*.toml"))}


def describe(path: Path) -> str:
    """The ``description`` of a sweep file, or "" if it has none (the file is not validated)."""
    try:
        with path.open("rb") as fh:
            text = tomllib.load(fh).get("description", "")
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    return text if isinstance(text, str) else ""


def sweep_path(name_or_path: str | Path) -> Path:
    """The file of a built-in sweep by name, or ``name_or_path`` itself if it is a file.

    A ``*.toml`` argument, or one that exists on disk, is a path (so a local file wins over
    a built-in of the same name only when written as a path); anything else is a name.

    Raises
    ------
    ConfigurationError
        A name that is no built-in sweep (the message lists them).
    """
    text = str(name_or_path)
    if "\0" in text:
        raise ConfigurationError(f"sweep {text!r}: contains a NUL character")
    path = Path(text)
    if text.endswith(".toml") or path.exists() or "/" in text:
        return path
    known = builtin_sweeps()
    if text in known:
        return known[text]
    raise ConfigurationError(
        f"unknown sweep {text!r}: neither a built-in sweep ({', '.join(known)}; see"
        " 'carsim sweep --list') nor a sweep file (FILE.toml)")
