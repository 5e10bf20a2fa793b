"""The 2-D layer of a frame (drawn with PIL): text panel, legend, scale bar and events.

Layout at any frame size (margins and text scale with the height): the text panel (time,
tracking error, distance to the ideal car, speed) top left with the list of past events
under it (beside it in the overview, which keeps its map clear of every panel); a banner
for a few seconds of video after each event, top centre; the deviation inset
(:mod:`carsim.render.inset`) top right; the strip chart (:mod:`carsim.render.chart`)
bottom right; the legend along the bottom; in the top-down view a scale bar above the
legend. Lengths and speeds are printed in the unit that fits them
(:func:`carsim.units.format_length`, :func:`~carsim.units.format_speed`): a final error of
0.57 mm reads ``0.568 mm``, not ``0.1 cm``.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from carsim.render.inset import GAP_RGBA, nice_below
from carsim.render.marks import MARK_RGBA
from carsim.render.scene import GHOST_RGBA, REFERENCE_RGBA, TRACE_RGBA
from carsim.render.text import TextCache
from carsim.units import format_length, format_speed

if TYPE_CHECKING:
    from PIL.ImageFont import FreeTypeFont, ImageFont

    Font = FreeTypeFont | ImageFont

#: How long an event's banner stays [s of video time].
BANNER_SECONDS = 3.0
#: Past events listed under the text panel at most (the latest).
MAX_LISTED_EVENTS = 4
#: The scale bar is the longest 1-2-5 length up to this fraction of the frame width.
SCALE_BAR_FRACTION = 0.18
#: Side length of one floor square [m] (scene.xml's checker, texrepeat 1 with texuniform).
FLOOR_SQUARE = 1.0
#: Events of the two cars of one kind at most this far apart [s] are shown as one.
SAME_EVENT_SECONDS = 0.5
#: The MuJoCo car's body colour (0..255) when the model does not give one (car.xml's).
CAR_RGB = (51, 89, 178)
#: Words for the event kinds of :class:`carsim.events.PolicyEvent` (others: the kind).
EVENT_WORDS = {"parked": "parked", "coast_start": "coasting starts",
               "coast_end": "coasting ends", "singular": "singular"}


@dataclass(frozen=True)
class FrameEvent:
    """An event as the overlay shows it: time [s], which car, what, why."""

    t: float
    car: str
    kind: str
    detail: str

    @property
    def words(self) -> str:
        return EVENT_WORDS.get(self.kind, self.kind.replace("_", " "))


def merge_events(events: Sequence[FrameEvent]) -> list[FrameEvent]:
    """Events sorted by time; the same event of both cars within
    :data:`SAME_EVENT_SECONDS` becomes one, naming both cars."""
    out: list[FrameEvent] = []
    for e in sorted(events, key=lambda e: e.t):
        same = next((i for i, o in enumerate(out) if o.kind == e.kind
                     and abs(o.t - e.t) <= SAME_EVENT_SECONDS and e.car not in o.car), None)
        if same is None:
            out.append(e)
        else:
            o = out[same]
            out[same] = FrameEvent(o.t, f"{o.car}, {e.car}", o.kind, o.detail)
    return out


def overlay_length(metres: float) -> str:
    """:func:`carsim.units.format_length`, with micrometres below 0.01 mm (``0.116 µm``,
    not ``0.000116 mm``, which would not fit the panel)."""
    if math.isfinite(metres) and 0.0 < abs(metres) < 1e-5:
        return f"{metres * 1e6:.3g} \u00b5m"
    return format_length(metres)


def font_path() -> str | None:
    """DejaVu Sans, which matplotlib ships; None if matplotlib is absent."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        return None
    path = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(path) if path.is_file() else None


def load_font(size: int) -> Font:
    """DejaVu Sans at ``size`` px, else Pillow's own scalable font."""
    from PIL import ImageFont

    path = font_path()
    if path is not None:
        return ImageFont.truetype(path, size)
    return ImageFont.load_default(size)


def panel_rows(t: float, error: float | None, gap: float | None, speed: float,
               speedup: float, video_end: tuple[float, float] | None = None,
               ) -> list[tuple[str, str]]:
    """The text panel's (label, value) rows; ``gap`` None without an ideal car;
    ``video_end`` (end of the video, end of the run) [s] when the video stops early."""
    rows = [("t", f"{t:.1f} s"),
            ("error", "n/a" if error is None else overlay_length(error))]
    if gap is not None:
        rows.append(("to ideal", overlay_length(gap)))
    rows.append(("speed", format_speed(speed)))
    if speedup != 1.0:
        rows.append(("playback", f"{speedup:g}x"))
    if video_end is not None:
        rows.append(("video ends", f"{video_end[0]:.0f} of {video_end[1]:.0f} s"))
    return rows


def scale_bar(m_per_px: float, width: int) -> tuple[float, float, str]:
    """(length [m], length [px], label) of the top-down view's scale bar."""
    length = nice_below(SCALE_BAR_FRACTION * width * m_per_px)
    return length, length / m_per_px, format_length(length)


def _col(rgba: Sequence[float]) -> tuple[int, int, int]:
    return (round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2]))


class Overlay:
    """Text panel, legend, scale bar and events, drawn with PIL onto RGB frames.

    Parameters
    ----------
    width, height : int
        Frame size [px]; text and margins scale with the height.
    speedup : float
        Simulation seconds per video second; shown as "playback" unless 1.
    ghost : bool
        Whether there is an ideal car (legend, distance row).
    title : str, optional
        First line of the panel.
    m_per_px : float
        Metres per pixel of a top-down view (draws a scale bar), 0 for the chase camera
        (the legend then gives the floor squares' size).
    goal, waypoints : bool
        Whether the legend names them.
    events : sequence of FrameEvent
        Shown as banners when they happen and listed afterwards.
    car_rgb : (int, int, int)
        Colour of the MuJoCo car's body (0..255), its swatch in the legend.
    events_beside : bool
        List the past events beside the text panel (where the banner shows) rather than
        under it: the overview keeps the whole top band for panels and fits its map below
        (:meth:`free_rect`).
    video_end : (float, float), optional
        (time the video ends, end of the run) [s] when the video stops before the run
        does: stated in the panel.
    right_edge : int, optional
        The event list and banner end left of this column [px] (the inset's column).

    Raises
    ------
    ImportError
        If Pillow cannot be imported.
    """

    def __init__(self, width: int, height: int, speedup: float, ghost: bool,
                 title: str | None, *, m_per_px: float = 0.0, goal: bool = False,
                 waypoints: bool = False, events: Sequence[FrameEvent] = (),
                 car_rgb: tuple[int, int, int] = CAR_RGB, events_beside: bool = False,
                 video_end: tuple[float, float] | None = None,
                 right_edge: int | None = None) -> None:
        from PIL import Image, ImageDraw

        self._Image, self._ImageDraw = Image, ImageDraw
        self._text = TextCache()
        self._fitted: dict[tuple[str, int, float], str] = {}
        self.width, self.height = width, height
        self.scale = scale = height / 480.0
        size = max(10, round(15 * scale))
        small = max(9, round(12.5 * scale))
        self.font = load_font(size)
        self.small = load_font(small)
        self.small_size = small  # [px]
        self.speedup = speedup
        self.title = title
        self.ghost = ghost
        self.car_rgb = car_rgb
        self.events_beside = events_beside
        self.video_end = video_end
        self.pad = round(8 * scale)
        self.line = round(size * 1.35)
        self.small_line = round(small * 1.3)
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        self.labels = [lab for lab, _ in panel_rows(0.0, 0.0, 0.0 if ghost else None, 0.0,
                                                    speedup, video_end)]
        label_w = max(probe.textlength(lab, font=self.font) for lab in self.labels)
        value_w = max(probe.textlength(v, font=self.font)  # type: ignore[arg-type]
                      for v in ("8888.8 s", "0.00888 mm", "-888 mm/s", "888 \u00b5m",
                                f"{speedup:g}x", *(v for lab, v in panel_rows(
                                    0.0, 0.0, None, 0.0, speedup, video_end)
                                    if lab == "video ends")))
        self.value_right = self.pad + round(label_w + value_w) + round(12 * scale)
        text_w = self.value_right - self.pad
        if title:
            text_w = max(text_w, round(probe.textlength(title, font=self.font)))
        rows = len(self.labels) + (1 if title else 0)
        self.panel = (self.pad, self.pad, self.pad + text_w + 2 * self.pad,
                      self.pad + rows * self.line + self.pad)
        self.panel_mask = self._rounded_mask(self.panel[2] - self.panel[0],
                                             self.panel[3] - self.panel[1], 0.55)
        self.events = merge_events(events)
        probe_w = max([probe.textlength(self._event_line(e), font=self.small)
                       for e in self.events] + [0.0])
        #: Width of the event list [px]: its longest line, within 45 % of the frame.
        self.events_w = min(round(0.45 * width), round(probe_w) + 2 * self.pad)
        self.events_w = max(self.events_w, self.panel[2] - self.panel[0])
        self.right_edge = width if right_edge is None else right_edge
        if events_beside:
            self.events_w = min(self.events_w, self.right_edge - self.panel[2] - 2 * self.pad)
        self.legend, self.legend_alpha, self.legend_at = self._legend(
            width, height, ghost, goal, waypoints, m_per_px == 0.0)
        # The frame-independent factors of the panel's and the legend's blends, once.
        self._panel_keep = 1.0 - self.panel_mask
        self._legend_keep = 1.0 - self.legend_alpha
        self._legend_ink = self.legend * self.legend_alpha
        self.bar = scale_bar(m_per_px, width) if m_per_px > 0 else None

    def set_scale(self, m_per_px: float) -> None:
        """The top-down view's scale [m/px], known once its map is fitted (the scale bar)."""
        self.bar = scale_bar(m_per_px, self.width) if m_per_px > 0 else None

    @property
    def events_box(self) -> tuple[int, int, int, int]:
        """Where the list of past events goes (x0, y0, x1, y1) [px] (its largest extent)."""
        h = (min(len(self.events), MAX_LISTED_EVENTS) + 1) * self.small_line + self.pad
        if self.events_beside:
            x0 = self.panel[2] + self.pad
            return (x0, self.pad, x0 + self.events_w, self.pad + h)
        x0, _, _, y1 = self.panel
        top = y1 + round(0.5 * self.pad)
        return (x0, top, x0 + self.events_w, top + h)

    @property
    def banner_box(self) -> tuple[int, int, int, int]:
        """Where an event's banner goes (x0, y0, x1, y1) [px]."""
        bx = self.panel[2] + self.pad
        return (bx, self.pad, min(bx + round(0.40 * self.width), self.right_edge - self.pad),
                self.pad + self.line + self.small_line + self.pad)

    @property
    def scale_bar_box(self) -> tuple[int, int, int, int]:
        """Where the scale bar goes (x0, y0, x1, y1) [px] (its longest possible extent)."""
        h = self.small_line + round(1.2 * self.pad)
        y1 = self.legend_top - round(0.5 * self.pad)
        return (self.pad, y1 - h, self.pad + round(SCALE_BAR_FRACTION * self.width)
                + 2 * self.pad, y1)

    def boxes(self) -> list[tuple[int, int, int, int]]:
        """Every rectangle (x0, y0, x1, y1) [px] this layer may cover in some frame."""
        lh, lw = self.legend.shape[:2]
        lx, ly = self.legend_at
        out = [self.panel, (lx, ly, lx + lw, ly + lh)]
        if self.events:
            out += [self.events_box, self.banner_box]
        if self.bar is not None:
            out.append(self.scale_bar_box)
        return out

    def free_rect(self, right: int) -> tuple[int, int, int, int]:
        """The part of the frame (left, top, right, bottom) [px] left of column ``right``
        that no panel of this layer covers in any frame: below the top band (text panel,
        events, banner), above the bottom band (scale bar, legend)."""
        top = max([self.panel[3]] + ([self.events_box[3], self.banner_box[3]]
                                     if self.events else []))
        bottom = self.scale_bar_box[1]
        return (self.pad, top + self.pad, right, bottom - self.pad)

    def _rounded_mask(self, w: int, h: int, alpha: float) -> np.ndarray:
        img = self._Image.new("L", (w, h), 0)
        self._ImageDraw.Draw(img).rounded_rectangle((0, 0, w - 1, h - 1), radius=self.pad,
                                                    fill=round(255 * alpha))
        return (np.asarray(img, dtype=np.float32) / 255.0)[..., None]

    @property
    def legend_top(self) -> int:
        """Top edge of the legend strip [px]."""
        return self.legend_at[1]

    def _legend(self, width: int, height: int, ghost: bool, goal: bool, waypoints: bool,
                squares: bool) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Pre-rendered legend strip (RGB and alpha) for the bottom-left corner."""
        Image, ImageDraw, scale = self._Image, self._ImageDraw, self.scale
        items: list[tuple[str, str]] = [("dash", "reference"), ("car", "MuJoCo car"),
                                        ("line", "its trace")]
        if ghost:
            items.append(("wire", "ideal car"))
        if goal:
            items.append(("ring", "goal"))
        if waypoints:
            items.append(("dot", "waypoints"))
        if squares:
            items.append(("none", f"squares {format_length(FLOOR_SQUARE)}"))
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        sw = round(22 * scale)
        gap = round(12 * scale)
        widths = [(0 if kind == "none" else sw + round(5 * scale))
                  + round(probe.textlength(t, font=self.small)) for kind, t in items]
        w = sum(widths) + gap * (len(items) - 1) + 2 * self.pad
        h = round(self.small_size * 1.3) + 2 * round(0.6 * self.pad)
        w = min(w, width - 2 * self.pad)
        rgb = Image.new("RGB", (w, h), (0, 0, 0))
        alpha = Image.new("L", (w, h), 0)
        ImageDraw.Draw(alpha).rounded_rectangle((0, 0, w - 1, h - 1), radius=self.pad,
                                                fill=140)
        draw, adraw = ImageDraw.Draw(rgb), ImageDraw.Draw(alpha)
        x, cy = self.pad, h // 2
        lw = max(2, round(3 * scale))
        r = round(5 * scale)
        for (kind, text), iw in zip(items, widths, strict=True):
            box = (x, cy - lw // 2, x + sw, cy + lw // 2)
            if kind == "dash":
                for k in range(3):
                    x0 = x + k * sw // 3
                    dash = (x0, cy - lw // 2, x0 + sw // 5, cy + lw // 2)
                    draw.rectangle(dash, fill=_col(REFERENCE_RGBA))
                    adraw.rectangle(dash, fill=255)
            elif kind == "line":
                draw.rectangle(box, fill=_col(TRACE_RGBA))
                adraw.rectangle(box, fill=255)
            elif kind == "car":
                body = (x + sw // 6, cy - r, x + sw - sw // 6, cy + r)
                draw.rectangle(body, fill=self.car_rgb)
                adraw.rectangle(body, fill=255)
            elif kind == "wire":
                box = (x, cy - r, x + sw, cy + r)
                draw.rectangle(box, outline=_col(GHOST_RGBA), width=max(1, lw - 1))
                adraw.rectangle(box, outline=255, width=max(1, lw - 1))
            elif kind in ("ring", "dot"):
                c = x + sw // 2
                rr = r if kind == "ring" else max(2, r // 2 + 1)
                ring = (c - rr, cy - rr, c + rr, cy + rr)
                draw.ellipse(ring, outline=_col(MARK_RGBA), width=max(1, lw - 1))
                adraw.ellipse(ring, outline=255, width=max(1, lw - 1))
            tx = x + (0 if kind == "none" else sw + round(5 * scale))
            draw.text((tx, cy), text, font=self.small, fill=(235, 235, 235), anchor="lm")
            adraw.text((tx, cy), text, font=self.small, fill=255, anchor="lm")
            x += iw + gap
        at = (self.pad, height - self.pad - h)
        return (np.asarray(rgb, dtype=np.float32),
                (np.asarray(alpha, dtype=np.float32) / 255.0)[..., None], at)

    def draw(self, frame: np.ndarray, t: float, error: float | None, gap: float | None,
             speed: float) -> None:
        """Draw the overlay onto ``frame`` (H, W, 3) uint8, in place."""
        x0, y0, x1, y1 = self.panel
        x1, y1 = min(x1, self.width), min(y1, self.height)  # a tiny frame clips the panel
        region = frame[y0:y1, x0:x1].astype(np.float32)
        region *= self._panel_keep[:y1 - y0, :x1 - x0]
        img = self._Image.fromarray(region.astype(np.uint8))
        draw = self._ImageDraw.Draw(img)
        row = 0
        if self.title:
            self._text.text(draw, (self.pad, self.pad), self.title, self.font, (255, 255, 255))
            row = 1
        for label, value in panel_rows(t, error, gap if self.ghost else None, speed,
                                       self.speedup, self.video_end):
            y = self.pad + row * self.line
            self._text.text(draw, (self.pad, y), label, self.font, (190, 190, 190))
            self._text.text(draw, (self.value_right, y), value, self.font, (250, 250, 250),
                            anchor="ra")
            row += 1
        frame[y0:y1, x0:x1] = np.asarray(img)
        lx, ly = self.legend_at
        lh, lw = self.legend.shape[:2]
        if ly >= 0:  # sub * (1 - alpha) + legend * alpha, in place
            sub = frame[ly:ly + lh, lx:lx + lw].astype(np.float32)
            sub *= self._legend_keep
            sub += self._legend_ink
            frame[ly:ly + lh, lx:lx + lw] = sub
        if self.bar is not None:
            self._draw_scale_bar(frame)
        if self.events:
            self._draw_events(frame, t)

    def _text_box(self, frame: np.ndarray, box: tuple[int, int, int, int],
                  lines: Sequence[tuple[str, tuple[int, int, int], Font]],
                  alpha: float = 0.6) -> None:
        """Lines of text in a darkened box (x0, y0, x1, y1), clipped to the frame."""
        x0, y0, x1, y1 = box
        x0, y0 = max(0, x0), max(0, y0)
        x1, y1 = min(self.width, x1), min(self.height, y1)
        if x1 - x0 < 4 or y1 - y0 < 4:
            return
        region = frame[y0:y1, x0:x1].astype(np.float32) * (1.0 - alpha)
        img = self._Image.fromarray(region.astype(np.uint8))
        draw = self._ImageDraw.Draw(img)
        y = round(0.4 * self.pad)
        for text, fill, font in lines:
            self._text.text(draw, (round(0.6 * self.pad), y), text, font, fill)
            y += self.line if font is self.font else self.small_line
        frame[y0:y1, x0:x1] = np.asarray(img)

    def _fit(self, text: str, font: Font, width: float) -> str:
        """``text``, cut with an ellipsis to ``width`` [px] (remembered: the event lines
        are the same in every frame)."""
        key = (text, id(font), width)
        fitted = self._fitted.get(key)
        if fitted is not None:
            return fitted
        probe = self._ImageDraw.Draw(self._Image.new("RGB", (8, 8)))
        cut = text
        if probe.textlength(cut, font=font) > width:  # type: ignore[arg-type]
            while cut and probe.textlength(cut + "\u2026", font=font) > width:  # type: ignore[arg-type]
                cut = cut[:-1]
            cut += "\u2026"
        self._fitted[key] = cut
        return cut

    @staticmethod
    def _event_line(e: FrameEvent) -> str:
        return f"{e.t:.1f} s {e.words} ({e.car})"

    def _draw_events(self, frame: np.ndarray, t: float) -> None:
        past = [e for e in self.events if e.t <= t + 1e-9]
        if not past:
            return
        # The list under the panel.
        shown = past[-MAX_LISTED_EVENTS:]
        last = past[-1]
        banner = t - last.t <= BANNER_SECONDS * self.speedup
        x0, top, x1, _ = self.events_box
        lines = [("events", (190, 190, 190), self.small)]
        lines += [(self._fit(self._event_line(e), self.small, x1 - x0 - self.pad),
                   (250, 250, 250), self.small) for e in shown]
        if not (banner and self.events_beside):  # beside the panel, the banner shows first
            self._text_box(frame, (x0, top, x1, top + len(lines) * self.small_line
                                   + self.pad), lines)
        # The banner of the latest event, for BANNER_SECONDS of video.
        if not banner:
            return
        bx, by0, bx1, by1 = self.banner_box
        bw = bx1 - bx
        head = self._fit(f"{last.t:.1f} s: {last.words}", self.font, bw - 2 * self.pad)
        detail = self._fit(f"{last.car}: {last.detail}", self.small, bw - 2 * self.pad)
        self._text_box(frame, (bx, by0, bx1, by1),
                       [(head, _col(MARK_RGBA), self.font), (detail, (240, 240, 240),
                                                             self.small)], alpha=0.7)

    def _draw_scale_bar(self, frame: np.ndarray) -> None:
        assert self.bar is not None
        _, length_px, label = self.bar
        h = self.small_line + round(1.2 * self.pad)
        x0 = self.pad
        y1 = self.legend_top - round(0.5 * self.pad)
        x1 = x0 + round(length_px) + 2 * self.pad
        region = frame[y1 - h:y1, x0:x1]
        if region.shape[0] != h or region.shape[1] != x1 - x0:
            return
        dark = (region.astype(np.float32) * 0.45).astype(np.uint8)
        img = self._Image.fromarray(dark)
        draw = self._ImageDraw.Draw(img)
        by = h - round(0.5 * self.pad) - 1
        bx0, bx1 = self.pad, self.pad + round(length_px)
        lw = max(2, round(3 * self.scale))
        draw.rectangle((bx0, by - lw + 1, bx1, by), fill=(255, 255, 255))
        for x in (bx0, bx1):
            draw.line([(x, by - 3 * lw), (x, by)], fill=(255, 255, 255), width=max(1, lw // 2))
        self._text.text(draw, (0.5 * (bx0 + bx1), by - lw - 1), label, self.small,
                        (255, 255, 255), anchor="md")
        region[:] = np.asarray(img)


def chart_colours() -> tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]]:
    """(MuJoCo error, ideal error, distance) colours of the strip chart (0..255)."""
    return _col(TRACE_RGBA), _col(GHOST_RGBA), _col(GAP_RGBA)

