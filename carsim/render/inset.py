"""The deviation inset: a top-down view centred on the MuJoCo car, in which the ideal car's
offset from it is drawn magnified.

The two cars agree to the millimetre, far below a pixel of any view that shows a whole
car, so the inset draws the MuJoCo car at true size, heading up, and the ideal car (magenta
outline) at the MuJoCo car's pose plus ``k`` times their difference in position and in
heading, ``k`` being the printed magnification. ``k`` is one value for the whole run (a
1-2-5 number, chosen so that the largest offset of the run fills about a third of the
inset), so that a shrinking or growing offset shows as such. A cyan arrow joins the two
rear axles, a fading cyan trail shows where the magnified offset has been over the last
seconds, and a scale bar gives the true length of the magnified offset.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from carsim.render.scene import GHOST_RGBA, CarShape
from carsim.units import format_length

if TYPE_CHECKING:
    from PIL import Image
    from PIL.ImageFont import FreeTypeFont, ImageFont

    Font = FreeTypeFont | ImageFont

#: Colour of the offset between the cars (arrow, trail, scale bar; the strip chart's gap).
GAP_RGBA = (0.25, 0.9, 1.0, 1.0)
#: Largest magnified offset as a fraction of the inset's half width.
TARGET_FRACTION = 0.35
#: Largest magnified heading difference [rad] that :func:`magnification` allows.
TARGET_ANGLE = math.radians(25.0)
#: Drawn heading differences are clipped to this [rad] (a larger one would be unreadable).
MAX_DRAWN_ANGLE = math.radians(60.0)
#: Magnification bounds.
MIN_MAGNIFICATION = 1.0
MAX_MAGNIFICATION = 1e6
#: Length of the offset's trail [s of simulation time].
TRAIL_SECONDS = 5.0
#: Samples of the trail drawn at most.
TRAIL_POINTS = 60
#: Supersampling of the inset's shapes (PIL draws polygons without anti-aliasing).
SUPERSAMPLE = 2
#: Half width of the view around the car's body centre, in car lengths.
VIEW_HALF_LENGTHS = 0.85


def nice_below(x: float) -> float:
    """Largest 1-2-5 number (..., 0.5, 1, 2, 5, 10, ...) not above ``x`` > 0."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0 ** e <= x * (1 + 1e-12):
            return m * 10.0 ** e
    return 10.0 ** e  # unreachable: 1 * 10**e <= x


def magnification(max_gap: float, max_angle: float, half_width: float) -> float:
    """The 1-2-5 magnification that draws the run's largest offset visibly but inside.

    Parameters
    ----------
    max_gap : float
        Largest distance between the cars' rear axles over the run [m].
    max_angle : float
        Largest heading difference [rad].
    half_width : float
        Half width of the inset's view [m].
    """
    limits = [MAX_MAGNIFICATION]
    if max_gap > 0:
        limits.append(TARGET_FRACTION * half_width / max_gap)
    if max_angle > 0:
        limits.append(TARGET_ANGLE / max_angle)
    k = min(limits)
    if k < MIN_MAGNIFICATION:
        return MIN_MAGNIFICATION
    return nice_below(k)


def magnification_label(k: float) -> str:
    """``"ideal car offset ×200"``."""
    return f"ideal car offset \u00d7{k:g}"


def _rgb(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    return (round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2]))


def _rect(center: tuple[float, float], half: tuple[float, float],
          yaw: float) -> list[tuple[float, float]]:
    """Corners (4 points) of a rectangle in the car frame (plain floats: a frame draws ten)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = half
    cx, cy = center
    return [(cx + c * lx - s * ly, cy + s * lx + c * ly)
            for lx, ly in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]


class _Extent:
    """A PIL ``ImageDraw`` that also records the bounding box [px] of what it draws.

    Only ``polygon`` and ``line`` (all the inset draws per frame); each point counts with a
    margin of its shape's line width plus 2 px.
    """

    def __init__(self, draw: object) -> None:
        self.draw = draw
        self._lo = [math.inf, math.inf]
        self._hi = [-math.inf, -math.inf]

    def _add(self, xy: list[tuple[float, float]], margin: float) -> None:
        xs, ys = [p[0] for p in xy], [p[1] for p in xy]
        lo, hi = self._lo, self._hi
        lo[0], lo[1] = min(lo[0], min(xs) - margin), min(lo[1], min(ys) - margin)
        hi[0], hi[1] = max(hi[0], max(xs) + margin), max(hi[1], max(ys) + margin)

    @property
    def box(self) -> list[float]:
        """(x0, y0, x1, y1) of everything drawn so far (infinite while nothing is)."""
        return [self._lo[0], self._lo[1], self._hi[0], self._hi[1]]

    def polygon(self, xy: list[tuple[float, float]], width: int = 1, **kw: object) -> None:
        self._add(xy, width + 2)
        self.draw.polygon(xy, width=width, **kw)  # type: ignore[attr-defined]

    def line(self, xy: list[tuple[float, float]], width: int = 1, **kw: object) -> None:
        self._add(xy, width + 2)
        self.draw.line(xy, width=width, **kw)  # type: ignore[attr-defined]


class DeviationInset:
    """The inset of one run (see the module docstring).

    Parameters
    ----------
    size : int
        Side of the square inset [px].
    shape : CarShape
        The car.
    car_rgb : tuple of int
        Colour of the MuJoCo car's body (0..255).
    t : ndarray, shape (N,)
        Times of the physics run [s].
    physics, ghost : ndarray, shape (N, 4)
        ``(x, y, theta, psi)`` of the MuJoCo car and of the ideal car at ``t``.
    font : PIL font
        For the labels.
    """

    def __init__(self, size: int, shape: CarShape, car_rgb: tuple[int, int, int],
                 t: np.ndarray, physics: np.ndarray, ghost: np.ndarray, font: Font) -> None:
        from PIL import Image, ImageDraw

        self._Image, self._ImageDraw = Image, ImageDraw
        self.size, self.shape, self.car_rgb, self.font = size, shape, car_rgb, font
        self.t = t
        d = ghost[:, :2] - physics[:, :2]
        c, s = np.cos(physics[:, 2]), np.sin(physics[:, 2])
        #: Offset of the ideal car's rear axle in the MuJoCo car's frame (forward, left) [m].
        self.rel = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
        self.dtheta = ghost[:, 2] - physics[:, 2]
        self.gap = np.hypot(d[:, 0], d[:, 1])
        self.psi_phys, self.psi_ghost = physics[:, 3], ghost[:, 3]
        length = 2.0 * float(shape.body_half[0])
        self.half_width = VIEW_HALF_LENGTHS * max(length, float(shape.wheelbase) + 2 *
                                                  shape.wheel_radius)
        self.center = (float(shape.body_pos[0]), 0.0)  # the body's centre, car frame [m]
        self.px_per_m = 0.5 * size / self.half_width
        finite = np.isfinite(self.gap) & np.isfinite(self.dtheta)
        self.k = magnification(float(np.max(self.gap[finite], initial=0.0)),
                               float(np.max(np.abs(self.dtheta[finite]), initial=0.0)),
                               self.half_width)
        self.label = magnification_label(self.k)
        # Scale bar: a 1-2-5 true length whose magnified bar is at most 40 % of the inset.
        self.bar_m = nice_below(0.4 * size / (self.k * self.px_per_m))
        self.bar_px = self.bar_m * self.k * self.px_per_m
        self.bar_label = f"{format_length(self.bar_m)} offset"
        self.background = self._background()
        #: The background at the inset's size: the pixels no shape of a frame touches.
        self.background_small = np.asarray(self.background.reduce(SUPERSAMPLE))

    def _background(self) -> Image.Image:
        """The static part at SUPERSAMPLE x size: opaque panel, label, scale bar."""
        ss, n = SUPERSAMPLE, self.size
        from PIL import ImageFont

        big = (self.font.font_variant(size=ss * self.font.size)
               if isinstance(self.font, ImageFont.FreeTypeFont) else self.font)
        img = self._Image.new("RGB", (n * ss, n * ss), (22, 24, 28))
        draw = self._ImageDraw.Draw(img)
        draw.rectangle((0, 0, n * ss - 1, n * ss - 1), outline=(110, 110, 110), width=ss)
        pad = ss * max(3, n // 30)
        label = self.label
        if draw.textlength(label, font=big) > n * ss - 2 * pad:  # a small frame
            label = f"offset \u00d7{self.k:g}"
        draw.text((pad, pad), label, font=big, fill=(245, 245, 245))
        gap_rgb = _rgb(GAP_RGBA)
        by = n * ss - pad - 2 * ss
        bx1 = pad + round(ss * self.bar_px)
        draw.line([(pad, by), (bx1, by)], fill=gap_rgb, width=2 * ss)
        for x in (pad, bx1):
            draw.line([(x, by - 4 * ss), (x, by)], fill=gap_rgb, width=ss)
        draw.text((bx1 + 4 * ss, by + ss), self.bar_label, font=big, fill=(235, 235, 235),
                  anchor="ld")
        return img

    def _to_px(self, pts: np.ndarray | list[tuple[float, float]],
               scale: float) -> list[tuple[float, float]]:
        """Car-frame points (n, 2) [m] to inset pixels (heading up, left to the left)."""
        half = 0.5 * self.size * scale
        ppm = self.px_per_m * scale
        cx, cy = self.center
        if isinstance(pts, list):
            return [(half - (y - cy) * ppm, half - (x - cx) * ppm) for x, y in pts]
        u = half - (pts[:, 1] - cy) * ppm
        v = half - (pts[:, 0] - cx) * ppm
        return list(zip(u.tolist(), v.tolist(), strict=True))

    def _car(self, draw: object, origin: tuple[float, float], yaw: float, psi: float,
             scale: float, fill: tuple[int, int, int] | None,
             outline: tuple[int, int, int] | None, width: int) -> None:
        """Footprint of a car (body and wheels) whose rear axle is at ``origin``."""
        sh = self.shape
        c, s = math.cos(yaw), math.sin(yaw)

        def at(p: np.ndarray) -> tuple[float, float]:
            return (origin[0] + c * p[0] - s * p[1], origin[1] + s * p[0] + c * p[1])

        left, right = sh.knuckles(psi)
        wheel_half = (sh.wheel_radius, sh.wheel_half_width)
        for k, steer in enumerate((0.0, 0.0, left, right)):
            corners = _rect(at(sh.wheels[k]), wheel_half, yaw + steer)
            draw.polygon(self._to_px(corners, scale),  # type: ignore[attr-defined]
                         fill=(95, 95, 95) if fill is not None else None, outline=outline,
                         width=width)
        body = _rect(at(sh.body_pos), (float(sh.body_half[0]), float(sh.body_half[1])), yaw)
        draw.polygon(self._to_px(body, scale), fill=fill, outline=outline,  # type: ignore[attr-defined]
                     width=width)

    def draw(self, frame: np.ndarray, at: tuple[int, int], k_index: int, a: float) -> None:
        """Draw the inset with its top-left corner at ``at`` (x, y) [px] onto ``frame``.

        ``k_index``, ``a`` are the interval and weight of the frame's time in ``t``
        (:meth:`carsim.render.qpos.Interp.weights`).
        """
        x0, y0 = at
        n = self.size
        region = frame[y0:y0 + n, x0:x0 + n]
        if region.shape[:2] != (n, n):
            return  # the frame is too small for the inset
        k1 = min(k_index + 1, self.t.shape[0] - 1)

        def lerp(v: np.ndarray) -> float:
            return float((1.0 - a) * v[k_index] + a * v[k1])

        rel = np.array([lerp(self.rel[:, 0]), lerp(self.rel[:, 1])]) * self.k
        dth = max(-MAX_DRAWN_ANGLE, min(MAX_DRAWN_ANGLE, self.k * lerp(self.dtheta)))
        ok = bool(np.all(np.isfinite(rel))) and math.isfinite(dth)
        ss = SUPERSAMPLE
        lw = ss * max(1, round(n / 170))  # line width of the 170 px inset at 480 px
        img = self.background.copy()
        draw = _Extent(self._ImageDraw.Draw(img))
        ghost_rgb = _rgb(GHOST_RGBA)
        gap_rgb = _rgb(GAP_RGBA)
        self._car(draw, (0.0, 0.0), 0.0, lerp(self.psi_phys), ss, self.car_rgb, None, 1)
        if not ok:  # a failed run's states: the MuJoCo car only
            self._reduce(region, img, draw.box)
            return
        # Trail of the magnified offset over the last TRAIL_SECONDS.
        tq = (1.0 - a) * self.t[k_index] + a * self.t[k1]
        lo = int(np.searchsorted(self.t, tq - TRAIL_SECONDS))
        idx = np.unique(np.linspace(lo, k_index, min(TRAIL_POINTS, k_index - lo + 1))
                        .round().astype(int)) if k_index > lo else np.zeros(0, dtype=int)
        trail = self.rel[idx] * self.k
        trail = trail[np.all(np.isfinite(trail), axis=1)]
        if trail.shape[0] >= 2:
            pts = self._to_px(np.vstack([trail, rel]), ss)
            draw.line(pts, fill=(gap_rgb[0] // 2, gap_rgb[1] // 2, gap_rgb[2] // 2), width=lw)
        draw.line(self._to_px(np.array([[0.0, 0.0], rel]), ss), fill=gap_rgb, width=2 * lw)
        self._car(draw, (float(rel[0]), float(rel[1])), dth, lerp(self.psi_ghost), ss, None,
                  ghost_rgb, 2 * lw)
        self._reduce(region, img, draw.box)

    def _reduce(self, region: np.ndarray, img: Image.Image, box: list[float]) -> None:
        """``region[:] = img.reduce(SUPERSAMPLE)``, reducing only the blocks within ``box``
        (x0, y0, x1, y1) [supersampled px], where the frame's shapes are: a block's
        average depends on that block alone, so the others are the reduced background's."""
        ss, n = SUPERSAMPLE, self.size
        if not all(math.isfinite(v) for v in box):
            region[:] = np.asarray(img.reduce(ss))
            return
        x0, y0 = max(0, math.floor(box[0] / ss)), max(0, math.floor(box[1] / ss))
        x1, y1 = min(n, math.ceil(box[2] / ss) + 1), min(n, math.ceil(box[3] / ss) + 1)
        region[:] = self.background_small
        if x1 > x0 and y1 > y0:
            region[y0:y1, x0:x1] = np.asarray(
                img.crop((x0 * ss, y0 * ss, x1 * ss, y1 * ss)).reduce(ss))
