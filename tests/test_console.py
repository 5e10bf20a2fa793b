"""Console output: the progress display on a terminal and in a log, and the table format."""

from __future__ import annotations

import io
import re
from itertools import pairwise

import pytest

import carsim.console as console
from carsim.console import BAR_WIDTH, LOG_EVERY, REDRAW_EVERY, Progress, format_table


class _Clock:
    """A stand-in for time.perf_counter that moves only when told."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def clock(monkeypatch) -> _Clock:
    c = _Clock()
    monkeypatch.setattr(console.time, "perf_counter", c)
    return c


def test_auto_mode_is_a_bar_on_a_terminal_and_lines_elsewhere() -> None:
    assert Progress("x", 10, "frames", stream=_Terminal()).mode == "bar"
    assert Progress("x", 10, "frames", stream=io.StringIO()).mode == "lines"


def test_unknown_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="auto, bar, lines or off"):
        Progress("x", 10, "frames", stream=io.StringIO(), mode="fancy")


def test_lines_mode_is_silent_for_quick_work(clock) -> None:
    out = io.StringIO()
    p = Progress("render", 10, "frames", stream=out)
    for k in range(1, 11):
        clock.now += 0.1
        p.update(k)
    p.update(10)  # a second report of the end changes nothing
    assert out.getvalue() == ""  # under LOG_EVERY: no line for work done in seconds


def test_lines_mode_prints_the_end_of_long_work_once(clock) -> None:
    out = io.StringIO()
    p = Progress("render", 10, "frames", stream=out)
    clock.now += LOG_EVERY + 1.0
    p.update(10)
    p.update(10)
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "\r" not in out.getvalue()
    assert lines[0].startswith("render 100.0%  10/10 frames")
    assert "1.7 frames/s" in lines[0]  # 10 frames in 6 s


def test_lines_mode_prints_every_log_interval_during_long_work(clock) -> None:
    out = io.StringIO()
    p = Progress("run", 100.0, "s", stream=out, rate_unit="sim s/s")
    for k in range(1, 100):
        clock.now += LOG_EVERY / 10
        p.update(float(k))
    lines = out.getvalue().splitlines()
    assert 9 <= len(lines) <= 10  # 99 updates over 49.5 s: one line per LOG_EVERY (5 s)
    walls = [float(line.rsplit(",", 1)[1].split()[0]) for line in lines]
    assert walls[0] >= LOG_EVERY and all(b - a >= LOG_EVERY for a, b in pairwise(walls))
    assert re.match(r"run +1\d\.0%  t = 1\d\.0/100 s +2\.0 sim s/s, ETA", lines[0]), lines[0]


def test_bar_mode_redraws_in_place_and_ends_the_line(clock) -> None:
    out = _Terminal()
    p = Progress("sim", 4, "frames", stream=out)
    clock.now += REDRAW_EVERY
    p.update(1)
    first = out.getvalue()
    assert first.startswith("\r[" + "#" * (BAR_WIDTH // 4) + "." * (BAR_WIDTH * 3 // 4) + "]")
    assert "\n" not in first
    p.update(2)  # too soon after the last redraw: nothing new
    assert out.getvalue() == first
    clock.now += REDRAW_EVERY
    p.update(4)
    assert out.getvalue().endswith("\n") and "[" + "#" * BAR_WIDTH + "]" in out.getvalue()


def test_close_ends_an_unfinished_bar_line_once(clock) -> None:
    out = _Terminal()
    p = Progress("sim", 4, "frames", stream=out)
    clock.now += 1.0
    p.update(1)
    p.close()
    p.close()
    assert out.getvalue().endswith(" \n") and out.getvalue().count("\n") == 1


def test_off_mode_writes_nothing_but_counts(clock) -> None:
    out = _Terminal()
    p = Progress("sim", 4, "frames", stream=out, mode="off")
    p.update(4)
    p.close()
    assert out.getvalue() == "" and p.done == 4


def test_format_table_pads_aligns_and_underlines() -> None:
    table = format_table([("metric", "value", "unit"), ("a_long_name", "1.5", "m"),
                          ("b", "12.25", "rad")], right=(1,))
    assert table == ("metric       value  unit\n"
                     "------------------------\n"
                     "a_long_name    1.5  m\n"
                     "b            12.25  rad")
