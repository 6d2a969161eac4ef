# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The Fig. 9 picture of a results folder: ``render_png``.

:func:`render_png` reads the files :func:`fsi_dlm.io.fields.write_fields` wrote
(nothing from memory) on rank 0 and draws the shear rate as an image, the
streamlines (:mod:`fsi_dlm.io.streamlines`) and every solid's deformed outline
over its undeformed one, with Pillow (no matplotlib: its import alone cost
about 0.6 s, more than the rest of the output of a small run); the drawing
primitives (canvas, layout, ticks, colours, PNG) are :mod:`fsi_dlm.io.drawing`.
The files are read with :func:`fsi_dlm.io.readback.read_h5_fields`.
"""

import itertools
import json
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.io import drawing
from fsi_dlm.io.drawing import BLACK, DPI, GREY, SS, WHITE
from fsi_dlm.io.files import atomic_write_bytes, on_root
from fsi_dlm.io.readback import read_h5_fields
from fsi_dlm.io.streamlines import _arrowheads, _grid, _raster, _sample, _streamlines

__all__ = ["render_png"]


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


class _Scene:
    """What the picture shows, read from the files: the fluid's mesh and fields, the solids.

    Args:
        outdir: Folder holding the files of :func:`fsi_dlm.io.fields.write_fields`.
        exaggeration: Displacement factor of the drawn outlines (``None``: a
            1-2-5 number making the largest displacement about 5% of the
            width of the widest solid).
    """

    def __init__(self, outdir: Path, exaggeration: float | None):
        fl = read_h5_fields(outdir / "fluid.h5", ["velocity", "shear_rate"])
        try:
            params = json.loads(fl["attrs"]["parameters"])
        except (KeyError, ValueError, TypeError):
            params = {}
        paper = isinstance(params, dict) and params.get("problem", "channel-bar") == "channel-bar"
        self.params, self.noun = params, "bar" if paper else "solid"
        self.velocity, self.gamma = fl["velocity"], fl["shear_rate"]
        xy = fl["geometry"]
        self.xy, self.tris = xy, _triangles(fl["topology"])
        self.lo, self.hi = xy.min(axis=0), xy.max(axis=0)
        self.size = self.hi - self.lo

        solids = []
        for so in _read_solids(outdir, fl):
            u = so["displacement"]
            x_ref = so["geometry"] - so["attrs"].get("deformation_scale", 1.0) * u
            solids.append((x_ref, u, _outline(so["topology"])))
        self.width = max(
            (np.ptp(x_ref[:, 0]) for x_ref, _, _ in solids), default=float(np.ptp(xy[:, 0]))
        )
        umax = max((float(np.linalg.norm(u, axis=1).max()) for _, u, _ in solids), default=0.0)
        if exaggeration is None:
            exaggeration = _nice(0.05 * self.width / umax) if umax > 0 else 1.0
        self.umax, self.exaggeration = umax, exaggeration
        #: the deformed outlines (displacement times ``exaggeration``) and the undeformed ones
        self.bars = [(x_ref + exaggeration * u)[loop] for x_ref, u, loop in solids]
        self.refs = [x_ref[loop] for x_ref, _, loop in solids]

    def in_bars(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which points lie inside a drawn (deformed) solid (:func:`_inside`)."""
        inside = np.zeros(len(points), dtype=bool)
        for bar in self.bars:
            inside |= _inside(points, bar, margin)
        return inside


def _draw(outdir: Path, title: str | None, exaggeration: float | None) -> bytes:
    """The picture of :func:`render_png`, as PNG bytes."""
    sc = _Scene(outdir, exaggeration)

    # The colour scale is set by the real fluid: nodes strictly inside a bar
    # (fictitious fluid, drawn over by the bar) are left out; it ends at the
    # 99th percentile, so that the two corner peaks do not flatten the rest.
    gamma = sc.gamma
    fluid = ~sc.in_bars(sc.xy, margin=1e-9 * sc.width)
    g_fluid = gamma[fluid] if fluid.any() else gamma
    gmax = float(np.percentile(g_fluid, 99))
    levels = np.linspace(0.0, gmax if gmax > 0 else 1.0, 25)

    L = drawing.layout(sc.lo, sc.hi)
    cv = drawing.Canvas(L["width"], L["height"])
    AW, AH = L["w"], L["h"]
    # data -> pixels of the axes layer
    origin = np.array([sc.lo[0], sc.hi[1]])
    scale = np.array([AW * SS / sc.size[0], -AH * SS / sc.size[1]])

    axes, d = _shear_rate_layer(cv, L, sc, levels)
    _draw_streamlines(d, cv, L, sc, origin, scale)
    _draw_solids(d, cv, sc, origin, scale)
    if sc.bars:  # a frame without particles has no legend
        _draw_legend(d, cv, L, sc.noun)
    cv.place(axes, (L["x0"], L["y0"]))
    _draw_axes(cv, L, sc)
    _draw_colour_bar(cv, L, levels)

    # the title, over the axes
    if title is None:
        try:
            title = _title(sc.params)
        except (KeyError, TypeError, AttributeError):
            title = outdir.name
    heading = (
        f"{title}: shear rate (max {g_fluid.max():.3g}), streamlines",
        f"{sc.noun} outline{'s' if len(sc.bars) > 1 else ''} with displacement "
        f"x {sc.exaggeration:g} (max |u| = {sc.umax:.3g})",
    )
    X0, Y0, pt = L["x0"], L["y0"], cv.pt
    cv.text((X0 + AW / 2, Y0 - 6 * pt - 1.2 * 12 * pt), heading[0], 12, "md")
    cv.text((X0 + AW / 2, Y0 - 6 * pt), heading[1], 12, "md")
    return cv.png()


def _to_px(p: np.ndarray, origin: np.ndarray, scale: np.ndarray) -> list[float]:
    """Data coordinates -> pixels of the axes layer, flat (``x0, y0, x1, y1, ...``)."""
    return ((p - origin) * scale).ravel().tolist()


def _shear_rate_layer(cv: drawing.Canvas, L: dict, sc: _Scene, levels: np.ndarray):
    """The axes layer, filled with the shear rate in colour bands; with its drawing context.

    The piecewise-linear field (cells split in triangles) at the centres of
    2 x 2 pixel blocks of the axes, in 24 colour bands (and a colour above
    the last level), as an image interpolated bilinearly; white outside the
    mesh.
    """
    Image, S, size, lo = cv.Image, SS, sc.size, sc.lo
    AW, AH = L["w"], L["h"]
    nx, ny = max(2, round(AW / 2)), max(2, round(AH / 2))
    gx = lo[0] + (np.arange(nx) + 0.5) * size[0] / nx
    gy = lo[1] + (np.arange(ny) + 0.5) * size[1] / ny
    owner, lam = _raster(sc.xy, sc.tris, gx, gy)
    g = _sample(owner, lam, sc.tris, sc.gamma)
    colours = drawing.band_colours()
    band = np.clip(np.floor(np.nan_to_num(g, nan=0.0) / levels[-1] * 24), 0, 24).astype(int)
    rgb = colours[band].reshape(ny, nx, 3)[::-1]
    img = Image.fromarray(np.ascontiguousarray(rgb)).resize((AW, AH), Image.Resampling.BILINEAR)
    missing = np.isnan(g).reshape(ny, nx)[::-1]
    if missing.any():  # outside the mesh: white, its edge blended as the colours
        alpha = Image.fromarray(np.where(missing, 0, 255).astype(np.uint8))
        white = Image.new("RGB", (AW, AH), WHITE)
        img = Image.composite(img, white, alpha.resize((AW, AH), Image.Resampling.BILINEAR))
    return cv.layer(img.resize((AW * S, AH * S), Image.Resampling.NEAREST))


def _draw_streamlines(d, cv: drawing.Canvas, L: dict, sc: _Scene, origin, scale) -> None:
    """Streamlines of the vertex velocity, on a coarser grid, stopping at the solids."""
    S, size = SS, sc.size
    sx, sy = _grid(sc.lo, sc.hi, 100)
    owner, lam = _raster(sc.xy, sc.tris, sx, sy)
    vel = _sample(owner, lam, sc.tris, sc.velocity)
    Xg, Yg = np.meshgrid(sx, sy)
    vel[sc.in_bars(np.c_[Xg.ravel(), Yg.ravel()])] = np.nan
    v = (vel[:, 0] + 1j * vel[:, 1]).reshape(Xg.shape)
    lines = _streamlines(sx, sy, v, density=1.2)
    for line in lines:
        d.line(_to_px(line, origin, scale), fill=WHITE, width=cv.width(0.7, S))
    for head in _arrowheads(lines, 0.06 * size[0] / (L["w"] / DPI)):  # 0.06 in long
        d.polygon(_to_px(head, origin, scale), fill=WHITE)


def _dots(cv: drawing.Canvas) -> tuple[float, float]:
    """Dash and gap lengths (pixels of a layer) of the dotted outline: matplotlib's ":" at 1 pt."""
    return 1.0 * cv.pt * SS, 1.65 * cv.pt * SS


def _draw_solids(d, cv: drawing.Canvas, sc: _Scene, origin, scale) -> None:
    """The solids: filled, the deformed outline, the undeformed one dotted over it."""
    S = SS
    on, off = _dots(cv)
    for bar in sc.bars:
        d.polygon(_to_px(bar, origin, scale), fill=GREY)
    for bar in sc.bars:
        d.line(_to_px(bar, origin, scale), fill=BLACK, width=cv.width(1.4, S), joint="curve")
    for ref in sc.refs:
        dashes = drawing.dashes(((ref - origin) * scale), on, off)
        for dash in dashes.reshape(-1, 4).tolist():
            d.line(dash, fill=WHITE, width=cv.width(1.0, S))


def _draw_legend(d, cv: drawing.Canvas, L: dict, noun: str) -> None:
    """The legend, in the upper right corner: a sample of each outline on the solids' fill."""
    pt, S = cv.pt, SS
    on, off = _dots(cv)
    fs = 8
    labels = (f"{noun}, deformed", f"{noun}, undeformed")
    font = cv.font(fs, S)
    tw = max(font.getbbox(s)[2] for s in labels)
    u8 = fs * pt * S  # the legend's unit: its font size
    row, gap, bpad, hl = 1.2 * u8, 0.5 * u8, 0.4 * u8, 2.0 * u8
    bx1, by0 = L["w"] * S - 0.5 * u8, 0.5 * u8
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
        d.rectangle((hx0, y - 0.3 * u8, hx1, y + 0.3 * u8), fill=GREY)
        if k == 0:
            d.line((hx0, y, hx1, y), fill=BLACK, width=cv.width(1.4, S))
        else:
            sample = drawing.dashes(np.array([[hx0, y], [hx1, y]]), on, off)
            for dash in sample.reshape(-1, 4).tolist():
                d.line(dash, fill=WHITE, width=cv.width(1.0, S))
        d.text((hx1 + 0.8 * u8, y), s, fill=BLACK, font=font, anchor="lm")


def _axis_marks(cv: drawing.Canvas) -> tuple[int, int, float]:
    """Line width, tick length and label gap of the axes and the colour bar, in pixels."""
    pt = cv.pt
    return cv.width(0.8), round(3.5 * pt), 3.5 * pt


def _draw_axes(cv: drawing.Canvas, L: dict, sc: _Scene) -> None:
    """The frame, ticks and labels of the axes."""
    pt, lo, hi, size = cv.pt, sc.lo, sc.hi, sc.size
    X0, Y0, AW, AH = L["x0"], L["y0"], L["w"], L["h"]
    lw, tick, pad = _axis_marks(cv)
    cv.draw.rectangle(
        (X0 - lw, Y0 - lw, X0 + AW + lw - 1, Y0 + AH + lw - 1), outline=BLACK, width=lw
    )
    xt, xl = drawing.ticks(lo[0], hi[0], min(9, int(AW / DPI * 72 // 30)))
    bottom = Y0 + AH
    for t, s in zip(xt, xl, strict=True):
        x = round(X0 + (t - lo[0]) * AW / size[0])
        cv.draw.line((x, Y0 + AH, x, Y0 + AH + tick), fill=BLACK, width=lw)
        bottom = max(bottom, cv.text((x, Y0 + AH + tick + pad), s, 10, "ma")[3])
    cv.text((X0 + AW / 2, bottom + 4 * pt), "x", 10, "ma")
    yt, yl = drawing.ticks(lo[1], hi[1], min(9, int(AH / DPI * 72 // 20)))
    left = X0
    for t, s in zip(yt, yl, strict=True):
        y = round(Y0 + AH - (t - lo[1]) * AH / size[1])
        cv.draw.line((X0 - tick, y, X0, y), fill=BLACK, width=lw)
        left = min(left, cv.text((X0 - tick - pad, y), s, 10, "rm")[0])
    cv.vtext((left - 4 * pt, Y0 + AH / 2), "y", 10, "rm")


def _draw_colour_bar(cv: drawing.Canvas, L: dict, levels: np.ndarray) -> None:
    """The colour bar, its ticks and label.

    24 bands and a triangle (5 % of the bands' length, inside the axes'
    height) in the colour above the last level, on a layer with a margin.
    """
    pt, S, Image = cv.pt, SS, cv.Image
    Y0, AH = L["y0"], L["h"]
    lw, tick, pad = _axis_marks(cv)
    colours = drawing.band_colours()
    cx0, cw = L["cx0"], L["cw"]
    m = 2 * lw
    main = AH / 1.05
    bar_im, bd = cv.layer(Image.new("RGB", ((cw + 2 * m) * S, (AH + 2 * m) * S), WHITE))
    yb = (AH + m) * S
    for k in range(24):
        y1, y2 = yb - k * main * S / 24, yb - (k + 1) * main * S / 24
        bd.rectangle((m * S, y2, (m + cw) * S, y1), fill=tuple(colours[k].tolist()))
    top = yb - main * S
    tri = [(m * S, top), ((m + cw) * S, top), ((m + cw / 2) * S, m * S)]
    bd.polygon(tri, fill=tuple(colours[24].tolist()))
    edge = [(m * S, yb), ((m + cw) * S, yb), tri[1], tri[2], tri[0], (m * S, yb)]
    bd.line(edge, fill=BLACK, width=cv.width(0.8, S), joint="curve")
    cv.place(bar_im, (cx0 - m, Y0 - m))
    right = cx0 + cw
    step = next(k for k in (3, 4, 6, 8, 12, 24) if 24 / k <= 2 * AH / DPI)
    for v in levels[::step]:
        y = round(Y0 + AH - v / levels[-1] * main)
        cv.draw.line((cx0 + cw, y, cx0 + cw + tick, y), fill=BLACK, width=lw)
        right = max(right, cv.text((cx0 + cw + tick + pad, y), f"{v:.3g}", 10, "lm")[2])
    cv.vtext((right + 4 * pt, Y0 + AH - main / 2), "shear rate", 10, "lm")


def render_png(
    outdir: Path,
    png: Path,
    title: str | None = None,
    exaggeration: float | None = None,
    comm: MPI.Comm = MPI.COMM_WORLD,
) -> Path:
    """Draw Fig. 9 of the paper from the files :func:`fsi_dlm.io.fields.write_fields` wrote.

    Rank 0 reads ``fluid.h5`` and the deformed solid files it lists
    (``solid_deformed.h5``, or one per solid) with h5py (nothing is taken
    from memory) and draws with Pillow (no matplotlib): the shear rate (Q1
    vertex averages, linear on the cells split in triangles) in 24 colour
    bands of matplotlib's turbo scale (:data:`fsi_dlm.io.drawing.TURBO_BANDS`), sampled at every
    other pixel of the axes and drawn as an image interpolated bilinearly
    (colour scale up to the 99th percentile of the values outside the
    solids, with a colour bar; the maximum is in the title); evenly spaced
    streamlines of the vertex velocity (bilinear on a regular grid, stopping
    at the solids; :mod:`fsi_dlm.io.streamlines`), with an arrowhead at the middle of
    each; and every solid, filled grey, deformed with the displacement
    multiplied by ``exaggeration`` (stated in the title), over its undeformed
    outline (dotted); a legend. The figure has a fixed layout fitted to the
    domain's aspect ratio (:func:`fsi_dlm.io.drawing.layout`), lines and polygons drawn at 3 x
    the resolution and reduced (smooth edges), text with Pillow's own
    FreeType font. The PNG is written atomically.

    Cost: about 0.1 s to import Pillow and h5py in a fresh process, and 0.1
    to 0.3 s to draw (F(50x50) to F(400x400); sampling the fields is linear
    in cells plus pixels).

    Args:
        outdir: Folder holding the files of :func:`fsi_dlm.io.fields.write_fields`.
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
