"""The text overlay of a frame: time, tracking error, speed, and a legend (drawn with PIL)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from carsim.render.scene import GHOST_BODY_RGBA, GHOST_WHEEL_RGBA, REFERENCE_RGBA, TRACE_RGBA


def font_path() -> str | None:
    """DejaVu Sans, which matplotlib ships; None if matplotlib is absent."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        return None
    path = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(path) if path.is_file() else None


class Overlay:
    """Text panel (time, error, speed) and a legend, drawn with PIL onto RGB frames.

    Parameters
    ----------
    width, height : int
        Frame size [px]; text and margins scale with the height.
    speedup : float
        Simulation seconds per video second; shown as "playback" unless 1.
    ghost : bool
        Whether the legend names the ideal kinematic car.
    title : str, optional
        First line of the panel.

    Raises
    ------
    ImportError
        If Pillow cannot be imported.
    """

    def __init__(self, width: int, height: int, speedup: float, ghost: bool,
                 title: str | None) -> None:
        from PIL import Image, ImageDraw, ImageFont

        self._Image, self._ImageDraw = Image, ImageDraw
        scale = height / 480.0
        size = max(10, round(15 * scale))
        small = max(9, round(12.5 * scale))
        path = font_path()
        self.font: ImageFont.FreeTypeFont | ImageFont.ImageFont
        self.small: ImageFont.FreeTypeFont | ImageFont.ImageFont
        if path is not None:
            self.font = ImageFont.truetype(path, size)
            self.small = ImageFont.truetype(path, small)
        else:  # Pillow's own font (scalable since Pillow 10.1)
            self.font = ImageFont.load_default(size)
            self.small = ImageFont.load_default(small)
        self.small_size = small  # [px]
        self.speedup = speedup
        self.title = title
        self.pad = round(8 * scale)
        self.line = round(size * 1.35)
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        self.labels = ["t", "error", "speed"] + (["playback"] if speedup != 1.0 else [])
        label_w = max(probe.textlength(lab, font=self.font) for lab in self.labels)
        value_w = max(probe.textlength(v, font=self.font)
                      for v in ("8888.8 s", "888.8 cm", "-8.88 m/s", f"{speedup:g}x"))
        self.value_right = self.pad + round(label_w + value_w) + round(12 * scale)
        text_w = self.value_right - self.pad
        if title:
            text_w = max(text_w, round(probe.textlength(title, font=self.font)))
        rows = len(self.labels) + (1 if title else 0)
        self.panel = (self.pad, self.pad, self.pad + text_w + 2 * self.pad,
                      self.pad + rows * self.line + self.pad)
        self.panel_mask = self._rounded_mask(self.panel[2] - self.panel[0],
                                             self.panel[3] - self.panel[1], 0.55)
        self.legend, self.legend_alpha, self.legend_at = self._legend(width, height, ghost,
                                                                       scale)

    def _rounded_mask(self, w: int, h: int, alpha: float) -> np.ndarray:
        img = self._Image.new("L", (w, h), 0)
        self._ImageDraw.Draw(img).rounded_rectangle((0, 0, w - 1, h - 1), radius=self.pad,
                                                    fill=round(255 * alpha))
        return (np.asarray(img, dtype=np.float32) / 255.0)[..., None]

    def _legend(self, width: int, height: int, ghost: bool,
                scale: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Pre-rendered legend strip (RGB and alpha) for the bottom-left corner."""
        Image, ImageDraw = self._Image, self._ImageDraw
        items: list[tuple[str, str]] = [("dash", "reference"), ("line", "MuJoCo car, trace")]
        if ghost:
            items.append(("box", "ideal kinematic car"))
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        sw = round(26 * scale)
        gap = round(14 * scale)
        widths = [sw + round(6 * scale) + round(probe.textlength(t, font=self.small))
                  for _, t in items]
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

        def col(rgba: tuple[float, ...]) -> tuple[int, int, int]:
            return tuple(round(255 * c) for c in rgba[:3])  # type: ignore[return-value]

        for (kind, text), iw in zip(items, widths, strict=True):
            if kind == "dash":
                for k in range(3):
                    x0 = x + k * sw // 3
                    box = (x0, cy - lw // 2, x0 + sw // 5, cy + lw // 2)
                    draw.rectangle(box, fill=col(REFERENCE_RGBA))
                    adraw.rectangle(box, fill=255)
            elif kind == "line":
                box = (x, cy - lw // 2, x + sw, cy + lw // 2)
                draw.rectangle(box, fill=col(TRACE_RGBA))
                adraw.rectangle(box, fill=255)
            else:
                box = (x, cy - round(5 * scale), x + sw, cy + round(5 * scale))
                draw.rectangle(box, fill=col(GHOST_BODY_RGBA), outline=col(GHOST_WHEEL_RGBA))
                adraw.rectangle(box, fill=200)
            tx = x + sw + round(6 * scale)
            draw.text((tx, cy), text, font=self.small, fill=(235, 235, 235), anchor="lm")
            adraw.text((tx, cy), text, font=self.small, fill=255, anchor="lm")
            x += iw + gap
        at = (self.pad, height - self.pad - h)
        return (np.asarray(rgb, dtype=np.float32),
                (np.asarray(alpha, dtype=np.float32) / 255.0)[..., None], at)

    def draw(self, frame: np.ndarray, t: float, error: float | None, speed: float) -> None:
        """Draw the overlay onto ``frame`` (H, W, 3) uint8, in place."""
        x0, y0, x1, y1 = self.panel
        region = frame[y0:y1, x0:x1].astype(np.float32)
        region *= 1.0 - self.panel_mask
        img = self._Image.fromarray(region.astype(np.uint8))
        draw = self._ImageDraw.Draw(img)
        values = [f"{t:.1f} s", "n/a" if error is None else f"{100.0 * error:.1f} cm",
                  f"{speed:.2f} m/s", f"{self.speedup:g}x"]
        row = 0
        if self.title:
            draw.text((self.pad, self.pad), self.title, font=self.font, fill=(255, 255, 255))
            row = 1
        for label, value in zip(self.labels, values, strict=False):
            y = self.pad + row * self.line
            draw.text((self.pad, y), label, font=self.font, fill=(190, 190, 190))
            draw.text((self.value_right, y), value, font=self.font, fill=(250, 250, 250),
                      anchor="ra")
            row += 1
        frame[y0:y1, x0:x1] = np.asarray(img)
        lx, ly = self.legend_at
        lh, lw = self.legend.shape[:2]
        sub = frame[ly:ly + lh, lx:lx + lw].astype(np.float32)
        frame[ly:ly + lh, lx:lx + lw] = (sub * (1.0 - self.legend_alpha)
                                         + self.legend * self.legend_alpha).astype(np.uint8)
