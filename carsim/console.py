"""Console output: the one progress display and the one table formatter of carsim.

A :class:`Progress` draws an updating ``\\r`` bar on a terminal and, when the output is not
a terminal (a log file, CI), prints a plain line every :data:`LOG_EVERY` seconds, so long
work is never silent.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import TextIO

#: A closed loop's progress callback: (simulated time, horizon) [s].
ProgressFn = Callable[[float, float], None]

#: Shortest interval between two redraws of a terminal bar [s] (the eye sees no more).
REDRAW_EVERY = 0.2
#: Interval between two plain progress lines when the output is not a terminal [s].
LOG_EVERY = 5.0
#: Width of the bar in characters.
BAR_WIDTH = 28


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is an interactive terminal."""
    return bool(getattr(stream, "isatty", lambda: False)())


class Progress:
    """Progress of ``total`` units of work, shown on ``stream``.

    Parameters
    ----------
    label : str
        What is being done (shown first on the line).
    total : float
        Amount of work when done (frames, runs, simulated seconds).
    unit : str
        Unit of the amounts, e.g. ``"frames"`` or ``"s"``.
    stream : text stream, optional
        Where to write (default ``sys.stderr``).
    mode : {"auto", "bar", "lines", "off"}
        ``"auto"``: a bar on a terminal, plain lines otherwise.
    rate_unit : str, optional
        Unit of the rate shown (default ``unit + "/s"``).
    """

    def __init__(self, label: str, total: float, unit: str, stream: TextIO | None = None,
                 mode: str = "auto", rate_unit: str | None = None) -> None:
        self.label = label
        self.total = float(total)
        self.unit = unit
        self.rate_unit = rate_unit if rate_unit is not None else f"{unit}/s"
        self.stream = stream if stream is not None else sys.stderr
        if mode == "auto":
            mode = "bar" if is_terminal(self.stream) else "lines"
        if mode not in ("bar", "lines", "off"):
            raise ValueError(f"progress mode {mode!r}: use auto, bar, lines or off")
        self.mode = mode
        self.start = time.perf_counter()
        self._last = -float("inf")
        self._open = False
        self._finished = False
        self.done = 0.0

    def _text(self, done: float, now: float) -> str:
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        frac = done / self.total if self.total > 0 else 1.0
        amount = (f"{done:.0f}/{self.total:.0f} {self.unit}" if self.unit != "s"
                  else f"t = {done:.1f}/{self.total:g} s")
        eta_text = f"ETA {eta:4.0f} s" if eta == eta else "ETA    ? s"
        return (f"{self.label} {100 * frac:5.1f}%  {amount}  {rate:6.1f} {self.rate_unit},"
                f" {eta_text}, {elapsed:5.1f} s wall")

    def update(self, done: float, note: str = "") -> None:
        """Report that ``done`` units are finished (``note`` is appended to the line)."""
        if self._finished:
            return
        self.done = done
        if self.mode == "off":
            return
        now = time.perf_counter()
        finished = done >= self.total
        every = REDRAW_EVERY if self.mode == "bar" else LOG_EVERY
        if not finished and now - self._last < every:
            return
        self._last = now
        self._finished = finished
        text = self._text(done, now) + (f"  {note}" if note else "")
        if self.mode == "bar":
            frac = min(1.0, done / self.total) if self.total > 0 else 1.0
            fill = round(BAR_WIDTH * frac)
            bar = f"[{'#' * fill}{'.' * (BAR_WIDTH - fill)}]"
            self.stream.write(f"\r{bar} {text} ")
            self._open = not finished
            if finished:
                self.stream.write("\n")
        elif now - self.start >= LOG_EVERY:
            self.stream.write(text + "\n")  # a log gets no line for work done in seconds
        else:
            return
        self.stream.flush()

    def close(self) -> None:
        """End an unfinished bar's line (after an error or an interruption)."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def format_table(rows: Sequence[Sequence[str]], right: Sequence[int] = ()) -> str:
    """A plain-text table: the first row is the header, underlined; columns padded.

    Parameters
    ----------
    rows : sequence of rows of str
        Header first; every row as long as the header.
    right : sequence of int
        Indices of the columns aligned to the right (numbers).
    """
    width = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r: Sequence[str]) -> str:
        cells = [f"{v:>{width[i]}}" if i in right else f"{v:<{width[i]}}"
                 for i, v in enumerate(r)]
        return "  ".join(cells).rstrip()

    lines = [line(r) for r in rows]
    lines.insert(1, "-" * max(len(s) for s in lines))
    return "\n".join(lines)
