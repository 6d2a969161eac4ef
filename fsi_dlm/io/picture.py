# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The Fig. 9 picture of a results folder, and the reader of the HDF5 files it draws from.

:func:`render_png` reads the files :func:`fsi_dlm.io.fields.write_fields` wrote
(nothing from memory) on rank 0 and draws the shear rate as an image, the
streamlines (:mod:`fsi_dlm.io.streamlines`) and every solid's deformed outline
over its undeformed one, with Pillow (no matplotlib: its import alone cost
about 0.6 s, more than the rest of the output of a small run).
"""

import functools
import itertools
import json
import struct
import zlib
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.io.files import atomic_write_bytes, on_root
from fsi_dlm.io.streamlines import _arrowheads, _grid, _raster, _sample, _streamlines

__all__ = ["read_h5_fields", "render_png"]


def _time_key(group) -> str:
    """The last time stamp of a ``/Function/<name>`` group (keys like ``0_5``)."""
    return max(group.keys(), key=lambda k: float(k.replace("_", ".", 1)))


def read_h5_fields(path: Path, names: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read a dolfinx XDMF's HDF5 file: geometry, topology and the last time of each field.

    The layout dolfinx 0.11 writes: ``/Mesh/<grid>/geometry`` (nodes, 2),
    ``/Mesh/<grid>/topology`` (cells, 4 or 3; the nodes of each
    quadrilateral or triangle in cyclic order, indices into the geometry), ``/Function/<name>/<t>``
    (nodes, 1 or 3: vectors padded to 3 components; or cells, 1 for DG0).
    Serial (h5py), call it on one rank.

    Args:
        path: The ``.h5`` file.
        names: Fields to read (default: all).

    Returns:
        ``geometry``, ``topology``, the fields by name (scalars flattened,
        vectors cut to 2 components) and the file attributes under ``attrs``.
    """
    import h5py

    out: dict = {}
    with h5py.File(path, "r") as f:
        (grid,) = f["Mesh"].keys()
        out["geometry"] = f[f"Mesh/{grid}/geometry"][:, :2]
        out["topology"] = f[f"Mesh/{grid}/topology"][:]
        for name in names if names is not None else f["Function"].keys():
            g = f[f"Function/{name}"]
            a = g[_time_key(g)][:]
            out[name] = a[:, 0] if a.shape[1] == 1 else a[:, :2]
        out["attrs"] = dict(f.attrs)
    return out


def _nice(x: float) -> float:
    """The 1, 2, 5 x 10^k number nearest ``x`` (in ratio)."""
    k = np.floor(np.log10(x))
    cands = np.array([1.0, 2.0, 5.0, 10.0]) * 10**k
    return float(cands[np.argmin(np.abs(np.log(cands / x)))])


def _outline(topology: np.ndarray) -> np.ndarray:
    """The boundary of a mesh as one closed loop of node indices.

    Args:
        topology: ``(cells, k)`` node indices, each cell's in cyclic order
            (triangles, quadrilaterals as XDMF stores them).
    """
    k = topology.shape[1]
    edges = np.concatenate([topology[:, [i, (i + 1) % k]] for i in range(k)])
    key = np.sort(edges, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    bnd = edges[counts[inv.ravel()] == 1]
    nxt = {}
    for a, b in bnd:
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    start = bnd[0, 0]
    loop, prev, cur = [start], -1, start
    while True:
        cand = [n for n in nxt[cur] if n != prev]
        prev, cur = cur, cand[0]
        if cur == start:
            break
        loop.append(cur)
    return np.array([*loop, start])


def _triangles(cells: np.ndarray) -> np.ndarray:
    """Cells with nodes in cyclic order (triangles, quadrilaterals) split into triangles."""
    k = cells.shape[1]
    return np.concatenate([cells[:, [0, i, i + 1]] for i in range(1, k - 1)])


def _title(p: dict) -> str:
    """The title head from the run parameters: problem (unless the paper's), set, meshes."""
    problem = str(p.get("problem", "channel-bar"))
    head = [] if problem == "channel-bar" else [Path(problem).stem]
    head.append(f"set {p['set']}")
    meshes = "/".join(f"{k[0].upper()}({p[k]})" for k in ("fluid", "solid") if k in p)
    return ", ".join(head + ([meshes] if meshes else []))


def _read_solids(outdir: Path, fl: dict) -> list[dict]:
    """The deformed solid files that ``fluid.h5`` lists (default ``solid_deformed.h5``)."""
    try:
        names = json.loads(fl["attrs"]["solids"])
    except (KeyError, ValueError, TypeError):
        names = ["solid_deformed.h5"]
    return [read_h5_fields(outdir / name, ["displacement"]) for name in names]


#: The 25 colours of the picture's shear-rate scale (24 bands and the colour above the
#: last level): matplotlib's ``turbo`` colour map at ``linspace(0, 1, 25)``, that is
#: entries ``floor(256 k / 24)`` (at most 255) of its 256-entry table, which is Google's
#: Turbo table (A. Mikhailov, "Turbo, an improved rainbow colormap for visualization",
#: Google AI blog, 2019; Apache-2.0), as 8-bit RGB (``(colour * 255).astype(uint8)``).
#: Embedded, so that drawing imports no matplotlib; ``tests/io/test_fields.py`` checks it
#: against matplotlib's table.
_TURBO_BANDS = (
    "30123b 3b2f7f 434eba 466be3 4584f9 3ba0fc 28bbeb 1ad1d2 1ae4b6 32f197 55fa76 80fe53 "
    "a4fc3b bef334 d8e335 edcf39 f9ba38 fe9e2e fa7d20 f26014 e3440a d02f04 b91e01 9a0e01 7a0402"
)

_DPI = 120  # pixels per inch of the picture
_SS = 3  # lines and polygons drawn at 3 x the resolution, then reduced (smooth edges)
_GREY = (191, 191, 191)  # the solids' fill (matplotlib's "0.75")
_WHITE, _BLACK = (255, 255, 255), (0, 0, 0)


def _band_colours() -> np.ndarray:
    """The 25 colours of :data:`_TURBO_BANDS`, ``(25, 3)`` uint8."""
    return np.frombuffer(bytes.fromhex(_TURBO_BANDS), dtype=np.uint8).reshape(-1, 3)


def _inside(points: np.ndarray, polygon: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Which points lie inside a closed polygon, farther than ``margin`` from its edges.

    Even-odd rule (a ray to the right crosses the edges an odd number of
    times); only the points in the polygon's bounding box are tested, edge by
    edge, so the cost is the box's points times the edges.

    Args:
        points: ``(n, 2)``.
        polygon: ``(k + 1, 2)`` vertices, the last equal to the first.
        margin: Points this close to an edge (or closer) count as outside.
    """
    x, y = points[:, 0], points[:, 1]
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    cand = np.flatnonzero((x > lo[0]) & (x < hi[0]) & (y > lo[1]) & (y < hi[1]))
    px, py = x[cand], y[cand]
    inside = np.zeros(cand.size, dtype=bool)
    near = np.zeros(cand.size, dtype=bool)
    for (x1, y1), (x2, y2) in itertools.pairwise(polygon):
        cross = (y1 > py) != (y2 > py)
        if y1 != y2:
            inside ^= cross & (px < x1 + (py - y1) * (x2 - x1) / (y2 - y1))
        if margin > 0:
            ex, ey = x2 - x1, y2 - y1
            ll = ex * ex + ey * ey
            t = np.clip(((px - x1) * ex + (py - y1) * ey) / ll, 0.0, 1.0) if ll > 0 else 0.0
            near |= np.hypot(px - x1 - t * ex, py - y1 - t * ey) <= margin
    out = np.zeros(len(points), dtype=bool)
    out[cand] = inside & ~near
    return out


def _ticks(a: float, b: float, nbins: int) -> tuple[np.ndarray, list[str]]:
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


def _dashes(pts: np.ndarray, on: float, off: float) -> np.ndarray:
    """The dashes of a dotted polyline: ``(dashes, 2, 2)`` start and end points.

    Dashes ``on`` long with gaps ``off`` from the first point on; each dash is
    the chord between its ends along the polyline (the dots are short).
    """
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    t0 = np.arange(0.0, s[-1], on + off)
    t1 = np.minimum(t0 + on, s[-1])
    ends = [np.c_[np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])] for t in (t0, t1)]
    return np.stack(ends, axis=1)


def _layout(lo: np.ndarray, hi: np.ndarray) -> dict[str, int]:
    """The picture's fixed layout, in pixels: its size and the boxes of the axes and colour bar.

    The axes are 5 in wide (or 6 in high for a tall domain) with the domain's
    aspect ratio; the figure is fitted around them (at least 7.1 in wide) at
    :data:`_DPI` pixels per inch, the axes in the middle (room for the title).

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
    px = {k: round(v * _DPI) for k, v in dict(x0=left, w=aw, h=ah, y0=top, cw=0.22).items()}
    px["width"] = round(fw * _DPI)
    px["height"] = px["y0"] + px["h"] + round(bottom * _DPI)
    px["cx0"] = px["x0"] + px["w"] + round(0.15 * _DPI)
    return px


@functools.lru_cache(maxsize=16)
def _font(pixels: int):
    """Pillow's own FreeType font (Aileron) at a size in pixels."""
    from PIL import ImageFont

    return ImageFont.load_default(size=pixels)


def _png(rgb: np.ndarray) -> bytes:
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


class _Canvas:
    """The picture, with Pillow; lengths are given in points (1/72 in).

    Text is drawn at the final resolution (FreeType smooths it); lines and
    polygons (which Pillow does not smooth) are drawn on layers at
    :data:`_SS` times the resolution (:meth:`layer`) and reduced into place.

    Args:
        width: Width in pixels.
        height: Height in pixels.
    """

    def __init__(self, width: int, height: int):
        from PIL import Image, ImageDraw

        self.Image, self.ImageDraw = Image, ImageDraw
        self.pt = _DPI / 72.0  # pixels per point
        self.im = Image.new("RGB", (width, height), _WHITE)
        self.draw = ImageDraw.Draw(self.im)

    def font(self, points: float, ss: int = 1):
        """The font at ``points`` size (on a layer of ``ss`` times the resolution)."""
        return _font(max(1, round(points * self.pt * ss)))

    def width(self, points: float, ss: int = 1) -> int:
        """A line width in pixels (on a layer of ``ss`` times the resolution), at least 1."""
        return max(1, round(points * self.pt * ss))

    def text(self, xy, s: str, points: float, anchor: str = "la") -> tuple[int, ...]:
        """Draw text (black); returns its bounding box."""
        font = self.font(points)
        self.draw.text(xy, s, fill=_BLACK, font=font, anchor=anchor)
        return self.draw.textbbox(xy, s, font=font, anchor=anchor)

    def vtext(self, xy, s: str, points: float, anchor: str = "mm") -> None:
        """Draw text turned by 90 degrees (read upwards); ``anchor``: ``mm``, ``rm`` or ``lm``."""
        font = self.font(points)
        l, t, r, b = font.getbbox(s)
        mask = self.Image.new("L", (r - l, b - t), 0)
        self.ImageDraw.Draw(mask).text((-l, -t), s, fill=255, font=font)
        mask = mask.transpose(self.Image.Transpose.ROTATE_90)
        x = {"m": xy[0] - mask.width // 2, "r": xy[0] - mask.width, "l": xy[0]}[anchor[0]]
        self.im.paste(_BLACK, (round(x), round(xy[1] - mask.height // 2)), mask)

    def layer(self, image):
        """An image at :data:`_SS` times the resolution and its RGBA drawing context."""
        return image, self.ImageDraw.Draw(image, "RGBA")  # RGBA fills blend (the legend)

    def place(self, layer, xy: tuple[int, int]) -> None:
        """Reduce a layer to the picture's resolution and paste it at ``xy`` (pixels)."""
        self.im.paste(layer.reduce(_SS), xy)

    def png(self) -> bytes:
        """The picture as PNG bytes (:func:`_png`)."""
        return _png(np.asarray(self.im))


def _draw(outdir: Path, title: str | None, exaggeration: float | None) -> bytes:
    """The picture of :func:`render_png`, as PNG bytes."""
    fl = read_h5_fields(outdir / "fluid.h5", ["velocity", "shear_rate"])
    try:
        params = json.loads(fl["attrs"]["parameters"])
    except (KeyError, ValueError, TypeError):
        params = {}
    paper = isinstance(params, dict) and params.get("problem", "channel-bar") == "channel-bar"
    noun = "bar" if paper else "solid"
    xy = fl["geometry"]
    tris = _triangles(fl["topology"])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    size = hi - lo

    solids = []
    for so in _read_solids(outdir, fl):
        u = so["displacement"]
        x_ref = so["geometry"] - so["attrs"].get("deformation_scale", 1.0) * u
        solids.append((x_ref, u, _outline(so["topology"])))
    width = max((np.ptp(x_ref[:, 0]) for x_ref, _, _ in solids), default=float(np.ptp(xy[:, 0])))
    umax = max((float(np.linalg.norm(u, axis=1).max()) for _, u, _ in solids), default=0.0)
    if exaggeration is None:
        exaggeration = _nice(0.05 * width / umax) if umax > 0 else 1.0
    bars = [(x_ref + exaggeration * u)[loop] for x_ref, u, loop in solids]
    refs = [x_ref[loop] for x_ref, _, loop in solids]

    def in_bars(points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        inside = np.zeros(len(points), dtype=bool)
        for bar in bars:
            inside |= _inside(points, bar, margin)
        return inside

    # The colour scale is set by the real fluid: nodes strictly inside a bar
    # (fictitious fluid, drawn over by the bar) are left out; it ends at the
    # 99th percentile, so that the two corner peaks do not flatten the rest.
    gamma = fl["shear_rate"]
    fluid = ~in_bars(xy, margin=1e-9 * width)
    g_fluid = gamma[fluid] if fluid.any() else gamma
    gmax = float(np.percentile(g_fluid, 99))
    levels = np.linspace(0.0, gmax if gmax > 0 else 1.0, 25)

    L = _layout(lo, hi)
    cv = _Canvas(L["width"], L["height"])
    pt, S, Image = cv.pt, _SS, cv.Image
    X0, Y0, AW, AH = L["x0"], L["y0"], L["w"], L["h"]
    origin, scale = np.array([lo[0], hi[1]]), np.array([AW * S / size[0], -AH * S / size[1]])

    def to_px(p: np.ndarray) -> list[float]:  # data -> pixels of the axes layer, flat
        return ((p - origin) * scale).ravel().tolist()

    # shear rate: the piecewise-linear field (cells split in triangles) at the
    # centres of 2 x 2 pixel blocks of the axes, in 24 colour bands (and a
    # colour above the last level), as an image interpolated bilinearly
    nx, ny = max(2, round(AW / 2)), max(2, round(AH / 2))
    gx = lo[0] + (np.arange(nx) + 0.5) * size[0] / nx
    gy = lo[1] + (np.arange(ny) + 0.5) * size[1] / ny
    owner, lam = _raster(xy, tris, gx, gy)
    g = _sample(owner, lam, tris, gamma)
    colours = _band_colours()
    band = np.clip(np.floor(np.nan_to_num(g, nan=0.0) / levels[-1] * 24), 0, 24).astype(int)
    rgb = colours[band].reshape(ny, nx, 3)[::-1]
    img = Image.fromarray(np.ascontiguousarray(rgb)).resize((AW, AH), Image.Resampling.BILINEAR)
    missing = np.isnan(g).reshape(ny, nx)[::-1]
    if missing.any():  # outside the mesh: white, its edge blended as the colours
        alpha = Image.fromarray(np.where(missing, 0, 255).astype(np.uint8))
        white = Image.new("RGB", (AW, AH), _WHITE)
        img = Image.composite(img, white, alpha.resize((AW, AH), Image.Resampling.BILINEAR))
    axes, d = cv.layer(img.resize((AW * S, AH * S), Image.Resampling.NEAREST))

    # streamlines of the vertex velocity, on a coarser grid, stopping at the bars
    sx, sy = _grid(lo, hi, 100)
    owner, lam = _raster(xy, tris, sx, sy)
    vel = _sample(owner, lam, tris, fl["velocity"])
    Xg, Yg = np.meshgrid(sx, sy)
    vel[in_bars(np.c_[Xg.ravel(), Yg.ravel()])] = np.nan
    v = (vel[:, 0] + 1j * vel[:, 1]).reshape(Xg.shape)
    lines = _streamlines(sx, sy, v, density=1.2)
    for line in lines:
        d.line(to_px(line), fill=_WHITE, width=cv.width(0.7, S))
    for head in _arrowheads(lines, 0.06 * size[0] / (AW / _DPI)):  # 0.06 in long
        d.polygon(to_px(head), fill=_WHITE)

    # the solids: filled, the deformed outline, the undeformed one dotted over it
    on, off = 1.0 * pt * S, 1.65 * pt * S  # matplotlib's ":" at 1 pt
    for bar in bars:
        d.polygon(to_px(bar), fill=_GREY)
    for bar in bars:
        d.line(to_px(bar), fill=_BLACK, width=cv.width(1.4, S), joint="curve")
    for ref in refs:
        dashes = _dashes(((ref - origin) * scale), on, off)
        for dash in dashes.reshape(-1, 4).tolist():
            d.line(dash, fill=_WHITE, width=cv.width(1.0, S))

    # the legend, in the upper right corner: a sample of each outline on the solids' fill
    if bars:  # a frame without particles has no legend
        fs = 8
        labels = (f"{noun}, deformed", f"{noun}, undeformed")
        font = cv.font(fs, S)
        tw = max(font.getbbox(s)[2] for s in labels)
        u8 = fs * pt * S  # the legend's unit: its font size
        row, gap, bpad, hl = 1.2 * u8, 0.5 * u8, 0.4 * u8, 2.0 * u8
        bx1, by0 = AW * S - 0.5 * u8, 0.5 * u8
        bx0 = bx1 - (2 * bpad + hl + 0.8 * u8 + tw)
        frame = (bx0, by0, bx1, by0 + 2 * bpad + 2 * row + gap)
        d.rounded_rectangle(
            frame,
            0.2 * u8,
            fill=(255, 255, 255, 204),
            outline=(204, 204, 204),
            width=cv.width(1, S),
        )
        for k, s in enumerate(labels):
            y = by0 + bpad + k * (row + gap) + row / 2
            hx0, hx1 = bx0 + bpad, bx0 + bpad + hl
            d.rectangle((hx0, y - 0.3 * u8, hx1, y + 0.3 * u8), fill=_GREY)
            if k == 0:
                d.line((hx0, y, hx1, y), fill=_BLACK, width=cv.width(1.4, S))
            else:
                sample = _dashes(np.array([[hx0, y], [hx1, y]]), on, off)
                for dash in sample.reshape(-1, 4).tolist():
                    d.line(dash, fill=_WHITE, width=cv.width(1.0, S))
            d.text((hx1 + 0.8 * u8, y), s, fill=_BLACK, font=font, anchor="lm")
    cv.place(axes, (X0, Y0))

    # the frame, ticks and labels of the axes
    lw, tick, pad = cv.width(0.8), round(3.5 * pt), 3.5 * pt
    cv.draw.rectangle(
        (X0 - lw, Y0 - lw, X0 + AW + lw - 1, Y0 + AH + lw - 1), outline=_BLACK, width=lw
    )
    xt, xl = _ticks(lo[0], hi[0], min(9, int(AW / _DPI * 72 // 30)))
    bottom = Y0 + AH
    for t, s in zip(xt, xl, strict=True):
        x = round(X0 + (t - lo[0]) * AW / size[0])
        cv.draw.line((x, Y0 + AH, x, Y0 + AH + tick), fill=_BLACK, width=lw)
        bottom = max(bottom, cv.text((x, Y0 + AH + tick + pad), s, 10, "ma")[3])
    cv.text((X0 + AW / 2, bottom + 4 * pt), "x", 10, "ma")
    yt, yl = _ticks(lo[1], hi[1], min(9, int(AH / _DPI * 72 // 20)))
    left = X0
    for t, s in zip(yt, yl, strict=True):
        y = round(Y0 + AH - (t - lo[1]) * AH / size[1])
        cv.draw.line((X0 - tick, y, X0, y), fill=_BLACK, width=lw)
        left = min(left, cv.text((X0 - tick - pad, y), s, 10, "rm")[0])
    cv.vtext((left - 4 * pt, Y0 + AH / 2), "y", 10, "rm")

    # the colour bar: 24 bands and a triangle (5 % of the bands' length, inside the
    # axes' height) in the colour above the last level, on a layer with a margin
    cx0, cw = L["cx0"], L["cw"]
    m = 2 * lw
    main = AH / 1.05
    bar_im, bd = cv.layer(Image.new("RGB", ((cw + 2 * m) * S, (AH + 2 * m) * S), _WHITE))
    yb = (AH + m) * S
    for k in range(24):
        y1, y2 = yb - k * main * S / 24, yb - (k + 1) * main * S / 24
        bd.rectangle((m * S, y2, (m + cw) * S, y1), fill=tuple(colours[k].tolist()))
    top = yb - main * S
    tri = [(m * S, top), ((m + cw) * S, top), ((m + cw / 2) * S, m * S)]
    bd.polygon(tri, fill=tuple(colours[24].tolist()))
    edge = [(m * S, yb), ((m + cw) * S, yb), tri[1], tri[2], tri[0], (m * S, yb)]
    bd.line(edge, fill=_BLACK, width=cv.width(0.8, S), joint="curve")
    cv.place(bar_im, (cx0 - m, Y0 - m))
    right = cx0 + cw
    step = next(k for k in (3, 4, 6, 8, 12, 24) if 24 / k <= 2 * AH / _DPI)
    for v in levels[::step]:
        y = round(Y0 + AH - v / levels[-1] * main)
        cv.draw.line((cx0 + cw, y, cx0 + cw + tick, y), fill=_BLACK, width=lw)
        right = max(right, cv.text((cx0 + cw + tick + pad, y), f"{v:.3g}", 10, "lm")[2])
    cv.vtext((right + 4 * pt, Y0 + AH - main / 2), "shear rate", 10, "lm")

    # the title, over the axes
    if title is None:
        try:
            title = _title(params)
        except (KeyError, TypeError, AttributeError):
            title = outdir.name
    heading = (
        f"{title}: shear rate (max {g_fluid.max():.3g}), streamlines",
        f"{noun} outline{'s' if len(bars) > 1 else ''} with displacement x {exaggeration:g} "
        f"(max |u| = {umax:.3g})",
    )
    cv.text((X0 + AW / 2, Y0 - 6 * pt - 1.2 * 12 * pt), heading[0], 12, "md")
    cv.text((X0 + AW / 2, Y0 - 6 * pt), heading[1], 12, "md")
    return cv.png()


def render_png(
    outdir: Path,
    png: Path,
    title: str | None = None,
    exaggeration: float | None = None,
    comm: MPI.Comm = MPI.COMM_WORLD,
) -> Path:
    """Draw Fig. 9 of the paper from the files :func:`write_fields` wrote.

    Rank 0 reads ``fluid.h5`` and the deformed solid files it lists
    (``solid_deformed.h5``, or one per solid) with h5py (nothing is taken
    from memory) and draws with Pillow (no matplotlib): the shear rate (Q1
    vertex averages, linear on the cells split in triangles) in 24 colour
    bands of matplotlib's turbo scale (:data:`_TURBO_BANDS`), sampled at every
    other pixel of the axes and drawn as an image interpolated bilinearly
    (colour scale up to the 99th percentile of the values outside the
    solids, with a colour bar; the maximum is in the title); evenly spaced
    streamlines of the vertex velocity (bilinear on a regular grid, stopping
    at the solids; :func:`_streamlines`), with an arrowhead at the middle of
    each; and every solid, filled grey, deformed with the displacement
    multiplied by ``exaggeration`` (stated in the title), over its undeformed
    outline (dotted); a legend. The figure has a fixed layout fitted to the
    domain's aspect ratio (:func:`_layout`), lines and polygons drawn at 3 x
    the resolution and reduced (smooth edges), text with Pillow's own
    FreeType font. The PNG is written atomically.

    Cost: about 0.1 s to import Pillow and h5py in a fresh process, and 0.1
    to 0.3 s to draw (F(50x50) to F(400x400); sampling the fields is linear
    in cells plus pixels).

    Args:
        outdir: Folder holding the files of :func:`write_fields`.
        png: The picture to write.
        title: Title head; default: the problem (unless the paper's), set and
            meshes recorded in ``fluid.h5``.
        exaggeration: Displacement factor of the drawn outlines; default: a
            1-2-5 number making the largest displacement about 5% of the width
            of the widest solid.
        comm: Communicator; rank 0 works, the others wait.

    Returns:
        ``png``.

    Raises:
        RuntimeError: On every rank, if drawing failed on rank 0 (e.g. a
            missing or unreadable file), with rank 0's error.

    Note:
        Collective.
    """
    outdir, png = Path(outdir), Path(png)
    on_root(
        comm,
        lambda: atomic_write_bytes(png, _draw(outdir, title, exaggeration)),
        f"cannot draw {png} from {outdir}",
    )
    return png
