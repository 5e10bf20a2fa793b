"""Atomic output: the final name appears only on success, with the umask's permissions."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from carsim.atomic import atomic_path, default_mode


@pytest.fixture
def umask_027() -> Iterator[int]:
    """Run the test under umask 027 (owner rw, group r, others nothing), then restore."""
    old = os.umask(0o027)
    try:
        yield 0o027
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_success_renames_the_temporary_file_into_place(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp != target
        assert tmp.suffix == ".csv"  # writers that pick a format from the suffix still work
        tmp.write_text("new\n")
        assert not target.exists()  # nothing carries the final name before the end
    assert target.read_text() == "new\n"
    assert list(tmp_path.iterdir()) == [target]


def test_success_replaces_an_existing_file(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with atomic_path(target) as tmp:
        tmp.write_text("new\n")
        assert target.read_text() == "old\n"
    assert target.read_text() == "new\n"
    assert list(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()],
                         ids=["error", "keyboard_interrupt"])
def test_exception_removes_the_temporary_and_leaves_the_target(tmp_path: Path,
                                                               exc: BaseException) -> None:
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    seen: list[Path] = []
    with pytest.raises(type(exc)), atomic_path(target) as tmp:
        seen.append(tmp)
        tmp.write_text("half a fi")
        raise exc
    assert target.read_text() == "old\n"
    assert not seen[0].exists()
    assert list(tmp_path.iterdir()) == [target]


def test_exception_without_a_previous_file_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt), atomic_path(tmp_path / "out.png") as tmp:
        tmp.write_bytes(b"\x89PNG")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_written_file_gets_the_umask_permissions_not_mkstemp_s(tmp_path: Path,
                                                                umask_027: int) -> None:
    """mkstemp creates 0600; the result must look like a plain open() under the umask."""
    with atomic_path(tmp_path / "atomic.txt") as tmp:
        tmp.write_text("x")
    with (tmp_path / "plain.txt").open("w") as fh:  # what the OS gives a plain file
        fh.write("x")
    assert _mode(tmp_path / "atomic.txt") == _mode(tmp_path / "plain.txt") == 0o640


def test_default_mode_is_what_the_os_gives_under_the_umask(tmp_path: Path,
                                                           umask_027: int) -> None:
    (tmp_path / "plain.txt").touch()
    (tmp_path / "plain_dir").mkdir()
    assert default_mode() == _mode(tmp_path / "plain.txt") == 0o640
    assert default_mode(directory=True) == _mode(tmp_path / "plain_dir") == 0o750
    assert os.umask(0o027) == umask_027  # reading the umask left it as it was
