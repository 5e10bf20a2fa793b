"""Text of the 2-D layer with its glyph masks rendered once: :meth:`TextCache.text`.

``ImageDraw.text`` rasterises the string with FreeType (``font.getmask2``) and then blends
the fill colour through that mask into the image (``draw_bitmap``). The rasterising is most
of a text's cost, and most texts of the layer are the same in every frame (the panel's
labels, the titles of the event list). :meth:`TextCache.text` keeps each string's mask and
repeats only the blend: the same two Pillow primitives with the same arguments as
``ImageDraw.text`` for a one-line text without stroke, so the pixels are the same
(tests/test_render.py compares them). Anything else (a multi-line text, a bitmap font)
goes through ``ImageDraw.text`` itself.
"""

from __future__ import annotations

import math
from typing import Any

#: Masks kept per cache; beyond it the cache starts afresh (the changing values of a long
#: video would otherwise accumulate).
MAX_MASKS = 2048

Font = Any
Draw = Any


class TextCache:
    """Glyph masks of one-line texts by font, string, anchor and sub-pixel start."""

    def __init__(self) -> None:
        from PIL import ImageFont

        self._FreeType = ImageFont.FreeTypeFont
        self._masks: dict[tuple[int, str, str, tuple[float, float], str, int],
                          tuple[Any, tuple[int, int]]] = {}
        self._fonts: dict[int, Font] = {}  # keeps the fonts of the keys alive

    def text(self, draw: Draw, xy: tuple[float, float], text: str, font: Font,
             fill: tuple[int, int, int], anchor: str | None = None) -> None:
        """``draw.text(xy, text, font=font, fill=fill, anchor=anchor)``, mask cached."""
        ink = getattr(draw, "_getink", None)
        if "\n" in text or not isinstance(font, self._FreeType) or ink is None:
            draw.text(xy, text, font=font, fill=fill, anchor=anchor)
            return
        anchor = anchor or "la"
        x, y = xy
        start = (math.modf(x)[0], math.modf(y)[0])
        mode = draw.fontmode
        value, fill_ink = ink(fill)
        colour = value if value is not None else fill_ink
        key = (id(font), text, anchor, start, mode, colour)
        hit = self._masks.get(key)
        if hit is None:
            if len(self._masks) >= MAX_MASKS:
                self._masks.clear()
            hit = self._masks[key] = font.getmask2(text, mode, None, None, None, 0, anchor,
                                                   colour, start, stroke_filled=True)
            self._fonts[id(font)] = font
        mask, offset = hit
        draw.draw.draw_bitmap((int(x) + offset[0], int(y) + offset[1]), mask, colour)


__all__ = ["MAX_MASKS", "TextCache"]
