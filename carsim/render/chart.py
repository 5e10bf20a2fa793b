"""The live strip chart: tracking errors of both cars and the distance between them.

A log-scale length axis (the errors fall from metres to below a millimetre, the distance
between the cars is micrometres to millimetres), time on the other axis over the whole
run, the curves drawn up to the frame's time. Each series is reduced once to one value per
pixel column (its largest in the column, so that no peak is lost). Curves that coincide
(the two cars' errors agree to the millimetre) stay readable: the first is drawn wide and a
dashed one on top lets it show between its dashes. The chart is opaque, so
its picture depends only on how many columns are drawn and is reused between frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from PIL.ImageFont import FreeTypeFont, ImageFont

    Font = FreeTypeFont | ImageFont

#: Smallest length the axis shows [m]; smaller values (and zeros) sit on the bottom line.
FLOOR = 1e-8
#: Most decades on the axis (the top decade is the largest value's).
MAX_DECADES = 8
#: Decade labels [m] -> text.
DECADE_LABELS = {-8: "10 nm", -7: "0.1 \u00b5m", -6: "1 \u00b5m", -5: "10 \u00b5m", -4: "0.1 mm",
                 -3: "1 mm", -2: "1 cm", -1: "10 cm", 0: "1 m", 1: "10 m", 2: "100 m",
                 3: "1 km"}


def decade_range(values: Sequence[np.ndarray]) -> tuple[int, int]:
    """(lowest, highest) decade exponent covering the finite positive values."""
    pos = np.concatenate([v[np.isfinite(v) & (v > 0)] for v in values])
    if pos.size == 0:
        return -4, -3
    hi = math.ceil(math.log10(max(float(pos.max()), FLOOR)) - 1e-9)
    lo = math.floor(math.log10(max(float(pos.min()), FLOOR)))
    lo = max(lo, hi - MAX_DECADES, round(math.log10(FLOOR)))
    return lo, max(hi, lo + 1)


class StripChart:
    """Strip chart of one run.

    Parameters
    ----------
    width, height : int
        Size of the chart [px].
    t : ndarray, shape (N,)
        Times [s].
    series : sequence of (label, values (N,) [m], rgb 0..255)
        The curves, drawn in this order (the last on top); the first one wide.
    font : PIL font
    dashed : sequence of int
        Indices of the series drawn dashed: on top of a curve they coincide with, the one
        below shows between the dashes.
    """

    def __init__(self, width: int, height: int, t: np.ndarray,
                 series: Sequence[tuple[str, np.ndarray, tuple[int, int, int]]],
                 font: Font, dashed: Sequence[int] = ()) -> None:
        from PIL import Image, ImageDraw

        self._Image, self._ImageDraw = Image, ImageDraw
        self.width, self.height = width, height
        self.dashed = frozenset(dashed)
        self.dash = max(4, round(height / 25))  # dash and gap length [px]
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.lo, self.hi = decade_range([v for _, v, _ in series])
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        pad = max(3, height // 25)
        label_w = max(probe.textlength(DECADE_LABELS.get(e, f"1e{e} m"), font=font)
                      for e in range(self.lo, self.hi + 1))
        line_h = round(font.size * 1.25) if hasattr(font, "size") else 12
        # Legend entries flow into lines of the chart's width.
        self.legend_at: list[tuple[int, int]] = []
        x, row = pad, 0
        for label, _, _ in series:
            w = 15 + round(probe.textlength(label, font=font))
            if x > pad and x + w > width - pad:
                x, row = pad, row + 1
            self.legend_at.append((x, pad + row * line_h + line_h // 2))
            x += w + 10
        top = pad + (row + 1) * line_h + line_h // 2
        self.plot = (pad + round(label_w) + 4, top, width - pad, height - pad - line_h)
        px0, py0, px1, py1 = self.plot
        self.columns = max(2, px1 - px0)
        # One value per column: the largest of the samples falling into it.
        span = max(self.t1 - self.t0, 1e-12)
        col = np.minimum((t - self.t0) / span * self.columns, self.columns - 1).astype(int)
        starts = np.searchsorted(col, np.arange(self.columns))
        has = np.zeros(self.columns, dtype=bool)
        has[np.unique(col)] = True
        self.series: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int]]] = []
        for _, v, rgb in series:
            vv = np.where(np.isfinite(v), np.maximum(v, FLOOR), np.nan)
            red = np.maximum.reduceat(vv, np.minimum(starts, len(vv) - 1))
            red[~has] = np.nan
            xs = px0 + np.arange(self.columns) + 0.5
            ys = py1 - (np.log10(red) - self.lo) / (self.hi - self.lo) * (py1 - py0)
            ys = np.clip(ys, py0, py1)
            self.series.append((xs, ys, rgb))
        self.background = self._background(series, font, pad, line_h)
        self._cache: tuple[int, np.ndarray] | None = None

    def _background(self, series: Sequence[tuple[str, np.ndarray, tuple[int, int, int]]],
                    font: Font, pad: int, line_h: int) -> np.ndarray:
        """Panel, grid, decade labels, time labels and the legend, (h, w, 3) uint8."""
        Image, ImageDraw = self._Image, self._ImageDraw
        w, h = self.width, self.height
        rgb = Image.new("RGB", (w, h), (22, 24, 28))
        draw = ImageDraw.Draw(rgb)
        px0, py0, px1, py1 = self.plot
        step = (py1 - py0) / (self.hi - self.lo)  # [px per decade]
        every = 1 if step >= 1.4 * line_h else 2 if step >= 0.7 * line_h else 3
        for e in range(self.lo, self.hi + 1):
            y = py1 - (e - self.lo) * step
            draw.line([(px0, y), (px1, y)], fill=(70, 70, 70), width=1)
            if (self.hi - e) % every == 0:
                draw.text((px0 - 4, y), DECADE_LABELS.get(e, f"1e{e} m"), font=font,
                          fill=(200, 200, 200), anchor="rm")
        draw.rectangle((px0, py0, px1, py1), outline=(110, 110, 110))
        draw.rectangle((0, 0, w - 1, h - 1), outline=(110, 110, 110))
        draw.text((px0, py1 + 2), f"{self.t0:g} s", font=font, fill=(200, 200, 200),
                  anchor="la")
        draw.text((px1, py1 + 2), f"{self.t1:g} s", font=font, fill=(200, 200, 200),
                  anchor="ra")
        for i, ((label, _, col), (x, y)) in enumerate(zip(series, self.legend_at,
                                                           strict=True)):
            if i in self.dashed:
                for x0 in (x, x + 8):
                    draw.line([(x0, y), (x0 + 4, y)], fill=col, width=3)
            else:
                draw.line([(x, y), (x + 12, y)], fill=col, width=3)
            draw.text((x + 15, y), label, font=font, fill=(230, 230, 230), anchor="lm")
        return np.asarray(rgb, dtype=np.uint8)

    def draw(self, frame: np.ndarray, at: tuple[int, int], tq: float) -> None:
        """Draw the chart up to time ``tq`` [s] with its top-left corner at ``at`` [px]."""
        x0, y0 = at
        w, h = self.width, self.height
        region = frame[y0:y0 + h, x0:x0 + w]
        if region.shape[:2] != (h, w):
            return
        span = max(self.t1 - self.t0, 1e-12)
        n = min(self.columns, max(1, math.ceil((tq - self.t0) / span * self.columns)))
        if self._cache is not None and self._cache[0] == n:
            region[:] = self._cache[1]
            return
        img = self._Image.fromarray(self.background)
        draw = self._ImageDraw.Draw(img)
        for i, (xs, ys, rgb) in enumerate(self.series):
            y = ys[:n]
            ok = np.isfinite(y)
            pts = list(zip(xs[:n][ok].tolist(), y[ok].tolist(), strict=True))
            width = (3 if i == 0 else 2) * max(1, round(h / 200))
            if len(pts) >= 2 and i in self.dashed:
                for k in range(0, len(pts) - 1, 2 * self.dash):
                    piece = pts[k:k + self.dash + 1]
                    if len(piece) >= 2:
                        draw.line(piece, fill=rgb, width=width)
            elif len(pts) >= 2:
                draw.line(pts, fill=rgb, width=width)
            if pts:
                cx, cy = pts[-1]
                draw.ellipse((cx - 2, cy - 2, cx + 2, cy + 2), fill=rgb)
        picture = np.asarray(img)
        self._cache = (n, picture)
        region[:] = picture
