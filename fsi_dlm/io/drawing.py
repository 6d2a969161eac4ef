# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The picture's drawing primitives, with Pillow: canvas, layout, ticks, dashes, colours, PNG.

:class:`Canvas` draws text at the final resolution and lines and polygons on
layers at :data:`SS` times the resolution (Pillow does not smooth them);
:func:`layout` fits the picture around axes of the domain's aspect ratio;
:func:`ticks` places axis ticks as matplotlib's default locator does;
:func:`dashes` cuts a polyline into the dashes of a dotted line;
:func:`band_colours` is the shear-rate colour scale (:data:`TURBO_BANDS`);
:func:`png_bytes` writes the PNG. Used by :mod:`fsi_dlm.io.picture`; no
matplotlib.
"""

import functools
import struct
import zlib

import numpy as np

__all__ = [
    "BLACK",
    "DPI",
    "GREY",
    "SS",
    "TURBO_BANDS",
    "WHITE",
    "Canvas",
    "band_colours",
    "dashes",
    "layout",
    "load_font",
    "png_bytes",
    "ticks",
]


#: The 25 colours of the picture's shear-rate scale (24 bands and the colour above the
#: last level): matplotlib's ``turbo`` colour map at ``linspace(0, 1, 25)``, that is
#: entries ``floor(256 k / 24)`` (at most 255) of its 256-entry table, which is Google's
#: Turbo table (A. Mikhailov, "Turbo, an improved rainbow colormap for visualization",
#: Google AI blog, 2019; Apache-2.0), as 8-bit RGB (``(colour * 255).astype(uint8)``).
#: Embedded, so that drawing imports no matplotlib; ``tests/io/test_drawing.py`` checks it
#: against matplotlib's table.
TURBO_BANDS = (
    "30123b 3b2f7f 434eba 466be3 4584f9 3ba0fc 28bbeb 1ad1d2 1ae4b6 32f197 55fa76 80fe53 "
    "a4fc3b bef334 d8e335 edcf39 f9ba38 fe9e2e fa7d20 f26014 e3440a d02f04 b91e01 9a0e01 7a0402"
)

#: Pixels per inch of the picture.
DPI = 120
#: Lines and polygons are drawn at this many times the resolution, then reduced (smooth edges).
SS = 3
#: The solids' fill (matplotlib's ``"0.75"``).
GREY = (191, 191, 191)
#: White, as RGB.
WHITE = (255, 255, 255)
#: Black, as RGB.
BLACK = (0, 0, 0)


def band_colours() -> np.ndarray:
    """The 25 colours of :data:`TURBO_BANDS`, ``(25, 3)`` uint8."""
    return np.frombuffer(bytes.fromhex(TURBO_BANDS), dtype=np.uint8).reshape(-1, 3)


def ticks(a: float, b: float, nbins: int) -> tuple[np.ndarray, list[str]]:
    """Tick positions and labels over ``[a, b]``: at most ``nbins`` steps of 1, 2, 2.5, 5 x 10^k.

    The rule of matplotlib's default locator (``MaxNLocator``); the labels
    carry the decimals the step needs, all alike (``0.0``, ``0.2``, ...).
    """
    raw = (b - a) / max(nbins, 1)
    scale = 10.0 ** np.floor(np.log10(raw))
    step = next(m * scale for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * scale >= raw * (1 - 1e-9))
    k = np.arange(np.ceil(a / step - 1e-9), np.floor(b / step + 1e-9) + 1)
    ticks = k * step + 0.0  # no -0.0
    d = next(
        d for d in range(8) if np.allclose(np.round(ticks, d), ticks, rtol=0, atol=1e-6 * step)
    )
    return ticks, [f"{t:.{d}f}" for t in ticks]


def dashes(pts: np.ndarray, on: float, off: float) -> np.ndarray:
    """The dashes of a dotted polyline: ``(dashes, 2, 2)`` start and end points.

    Dashes ``on`` long with gaps ``off`` from the first point on; each dash is
    the chord between its ends along the polyline (the dots are short).
    """
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    t0 = np.arange(0.0, s[-1], on + off)
    t1 = np.minimum(t0 + on, s[-1])
    ends = [np.c_[np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])] for t in (t0, t1)]
    return np.stack(ends, axis=1)


def layout(lo: np.ndarray, hi: np.ndarray) -> dict[str, int]:
    """The picture's fixed layout, in pixels: its size and the boxes of the axes and colour bar.

    The axes are 5 in wide (or 6 in high for a tall domain) with the domain's
    aspect ratio; the figure is fitted around them (at least 7.1 in wide) at
    :data:`DPI` pixels per inch, the axes in the middle (room for the title).

    Returns:
        ``width, height`` of the picture; ``x0, y0, w, h`` of the axes (``y0``
        from the top); ``cx0, cw`` of the colour bar (as high as the axes).
    """
    left, right, bottom, top = 0.8, 1.3, 0.65, 0.7
    size = hi - lo
    aw, ah = 5.0, 5.0 * size[1] / size[0]
    if ah > 6.0:
        aw, ah = 6.0 * size[0] / size[1], 6.0
    fw = max(7.1, left + aw + right)
    left = 0.5 * (fw - aw - right + left)
    px = {k: round(v * DPI) for k, v in dict(x0=left, w=aw, h=ah, y0=top, cw=0.22).items()}
    px["width"] = round(fw * DPI)
    px["height"] = px["y0"] + px["h"] + round(bottom * DPI)
    px["cx0"] = px["x0"] + px["w"] + round(0.15 * DPI)
    return px


@functools.lru_cache(maxsize=16)
def load_font(pixels: int):
    """Pillow's own FreeType font (Aileron) at a size in pixels."""
    from PIL import ImageFont

    return ImageFont.load_default(size=pixels)


def png_bytes(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB image, ``(height, width, 3)`` uint8, as PNG bytes.

    Written here (the chunks of the PNG specification, W3C/ISO 15948: signature,
    ``IHDR``, one ``IDAT``, ``IEND``; every row with filter type 0) rather than
    by Pillow, whose ``save`` imports its image plugins and tries every row
    filter: on the picture's large flat areas unfiltered rows at zlib level 1
    are about 3 times faster to write and no larger.
    """

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    h, w, _ = rgb.shape
    raw = np.zeros((h, 1 + 3 * w), dtype=np.uint8)  # a leading 0 per row: no filter
    raw[:, 1:] = rgb.reshape(h, 3 * w)
    head = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bits, RGB, deflate, no interlace
    return b"".join(
        (
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", head),
            chunk(b"IDAT", zlib.compress(raw.tobytes(), 1)),
            chunk(b"IEND", b""),
        )
    )


class Canvas:
    """The picture, with Pillow; lengths are given in points (1/72 in).

    Text is drawn at the final resolution (FreeType smooths it); lines and
    polygons (which Pillow does not smooth) are drawn on layers at
    :data:`SS` times the resolution (:meth:`layer`) and reduced into place.

    Args:
        width: Width in pixels.
        height: Height in pixels.
    """

    def __init__(self, width: int, height: int):
        from PIL import Image, ImageDraw

        self.Image, self.ImageDraw = Image, ImageDraw
        self.pt = DPI / 72.0  # pixels per point
        self.im = Image.new("RGB", (width, height), WHITE)
        self.draw = ImageDraw.Draw(self.im)

    def font(self, points: float, ss: int = 1):
        """The font at ``points`` size (on a layer of ``ss`` times the resolution)."""
        return load_font(max(1, round(points * self.pt * ss)))

    def width(self, points: float, ss: int = 1) -> int:
        """A line width in pixels (on a layer of ``ss`` times the resolution), at least 1."""
        return max(1, round(points * self.pt * ss))

    def text(self, xy, s: str, points: float, anchor: str = "la") -> tuple[int, ...]:
        """Draw text (black); returns its bounding box."""
        font = self.font(points)
        self.draw.text(xy, s, fill=BLACK, font=font, anchor=anchor)
        return self.draw.textbbox(xy, s, font=font, anchor=anchor)

    def vtext(self, xy, s: str, points: float, anchor: str = "mm") -> None:
        """Draw text turned by 90 degrees (read upwards); ``anchor``: ``mm``, ``rm`` or ``lm``."""
        font = self.font(points)
        l, t, r, b = font.getbbox(s)
        mask = self.Image.new("L", (r - l, b - t), 0)
        self.ImageDraw.Draw(mask).text((-l, -t), s, fill=255, font=font)
        mask = mask.transpose(self.Image.Transpose.ROTATE_90)
        x = {"m": xy[0] - mask.width // 2, "r": xy[0] - mask.width, "l": xy[0]}[anchor[0]]
        self.im.paste(BLACK, (round(x), round(xy[1] - mask.height // 2)), mask)

    def layer(self, image):
        """An image at :data:`SS` times the resolution and its RGBA drawing context."""
        return image, self.ImageDraw.Draw(image, "RGBA")  # RGBA fills blend (the legend)

    def place(self, layer, xy: tuple[int, int]) -> None:
        """Reduce a layer to the picture's resolution and paste it at ``xy`` (pixels)."""
        self.im.paste(layer.reduce(SS), xy)

    def png(self) -> bytes:
        """The picture as PNG bytes (:func:`png_bytes`)."""
        return png_bytes(np.asarray(self.im))
