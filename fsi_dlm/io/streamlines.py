# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Fields of a triangulation sampled on a pixel grid, and evenly spaced streamlines.

Vectorised numpy versions of what matplotlib's ``tricontourf`` and
``streamplot`` do for :mod:`fsi_dlm.io.picture`, at a fraction of their cost on
the meshes of a run (the picture was the larger part of the output phase).
"""

import numpy as np

__all__: list[str] = []


def _raster(
    xy: np.ndarray, tris: np.ndarray, x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Locate the points of a regular grid in a triangulation.

    Each triangle visits only the grid points of its bounding box; the
    triangles are grouped by box size (powers of two) and every group is
    treated with a few vectorised array operations, so the cost grows with
    the number of triangles plus grid points (no search structure).

    Args:
        xy: Node coordinates, ``(nodes, 2)``.
        tris: Triangles, ``(triangles, 3)`` node indices.
        x: Grid abscissae, evenly spaced, increasing (at least 2).
        y: Grid ordinates, evenly spaced, increasing (at least 2).

    Returns:
        ``owner`` (``len(y) * len(x)``, row-major in ``y``): the triangle
        holding each grid point, -1 outside every triangle; ``lam``
        (same length, 2): the barycentric coordinates of the point with
        respect to the triangle's second and third node.
    """
    nx, ny = len(x), len(y)
    x0, y0 = x[0], y[0]
    hx, hy = (x[-1] - x0) / (nx - 1), (y[-1] - y0) / (ny - 1)
    P = xy[tris]
    ax_, ay_ = P[:, 0, 0], P[:, 0, 1]
    e1x, e1y = P[:, 1, 0] - ax_, P[:, 1, 1] - ay_
    e2x, e2y = P[:, 2, 0] - ax_, P[:, 2, 1] - ay_
    det = e1x * e2y - e1y * e2x
    lo, hi = P.min(axis=1), P.max(axis=1)
    i0 = np.clip(np.ceil((lo[:, 0] - x0) / hx - 1e-9), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 0] - x0) / hx + 1e-9), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil((lo[:, 1] - y0) / hy - 1e-9), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 1] - y0) / hy + 1e-9), -1, ny - 1).astype(np.int64)
    w, h = i1 - i0 + 1, j1 - j0 + 1
    scale = np.abs(det).max() if det.size else 1.0
    keep = (np.abs(det) > 1e-14 * scale) & (w > 0) & (h > 0)
    owner = np.full(nx * ny, -1, dtype=np.int64)
    lam = np.zeros((nx * ny, 2))
    size_class = np.ceil(np.log2(np.maximum(np.maximum(w, h), 1))).astype(np.int64)
    tol = 1e-10
    for c in np.unique(size_class[keep]):
        t = np.flatnonzero(keep & (size_class == c))
        W, H = int(w[t].max()), int(h[t].max())
        dj = np.arange(H)
        cw, ch = w[t][:, None], h[t][:, None]
        ci0, cj = i0[t][:, None], j0[t][:, None] + dj
        py = y[np.minimum(cj, ny - 1)] - ay_[t][:, None]
        cax, ce1x, ce1y, ce2x, ce2y, cdet = (a[t][:, None] for a in (ax_, e1x, e1y, e2x, e2y, det))
        for di in range(W):
            i = ci0 + di
            m = (cw > di) & (ch > dj)
            px = x[np.minimum(i, nx - 1)] - cax
            l1 = (px * ce2y - py * ce2x) / cdet
            l2 = (ce1x * py - ce1y * px) / cdet
            m &= (l1 >= -tol) & (l2 >= -tol) & (l1 + l2 <= 1 + tol)
            k = (cj * nx + i)[m]
            owner[k] = np.broadcast_to(t[:, None], m.shape)[m]
            lam[k, 0], lam[k, 1] = l1[m], l2[m]
    return owner, lam


def _sample(owner: np.ndarray, lam: np.ndarray, tris: np.ndarray, values: np.ndarray):
    """Linear interpolation of nodal ``values`` at the points located by :func:`_raster`.

    Returns:
        ``(points, *values.shape[1:])``, NaN at the points outside.
    """
    inside = owner >= 0
    tri = tris[owner[inside]]
    l1, l2 = lam[inside, 0], lam[inside, 1]
    v = values[tri]
    if v.ndim == 3:
        l1, l2 = l1[:, None], l2[:, None]
    out = np.full((owner.size, *values.shape[1:]), np.nan)
    out[inside] = v[:, 0] * (1 - l1 - l2) + v[:, 1] * l1 + v[:, 2] * l2
    return out


def _grid(lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Evenly spaced abscissae and ordinates over a box, about ``n * n`` points in all.

    The spacing is about the same both ways (``sqrt(area) / n``).
    """
    size = hi - lo
    m = np.maximum(2, np.round(n * size / np.sqrt(size[0] * size[1])).astype(int) + 1)
    return np.linspace(lo[0], hi[0], m[0]), np.linspace(lo[1], hi[1], m[1])


def _arrowheads(lines: list[np.ndarray], length: float) -> np.ndarray:
    """One arrowhead triangle (``(lines, 3, 2)``) at the middle of each polyline, along it."""
    heads = []
    for pts in lines:
        if len(pts) < 2:
            continue
        seg = np.diff(pts, axis=0)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        if s[-1] <= 0:
            continue
        k = min(int(np.searchsorted(s, 0.5 * s[-1])), len(seg)) - 1
        k = max(k, 0)
        d = seg[k] / max(np.hypot(*seg[k]), 1e-300)
        tip = pts[k] + d * (0.5 * s[-1] - s[k])
        nrm = np.array([-d[1], d[0]])
        base = tip - length * d
        heads.append([tip, base + 0.5 * length * nrm, base - 0.5 * length * nrm])
    return np.array(heads).reshape(-1, 3, 2)


class _Tracer:
    """Streamline paths through a velocity sampled on a regular grid, many at once.

    Args:
        x: Grid abscissae (evenly spaced, increasing).
        y: Grid ordinates (evenly spaced, increasing).
        v: Velocity ``vx + 1j * vy`` at the grid points, ``(len(y), len(x))``;
            NaN where there is no flow (outside the fluid, inside a bar).
        cell: Size of the occupancy cells (about; they divide the box evenly).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, v: np.ndarray, cell: float):
        self.x0, self.y0 = x[0], y[0]
        self.hx, self.hy = x[1] - x[0], y[1] - y[0]
        self.ny, self.nx = v.shape
        self.V = np.where(np.isfinite(v), v, np.nan).ravel()
        W, H = x[-1] - x[0], y[-1] - y[0]
        self.mx = max(1, int(np.ceil(W / cell - 1e-9)))
        self.my = max(1, int(np.ceil(H / cell - 1e-9)))
        self.cx, self.cy = W / self.mx, H / self.my
        self.box = (x[0], x[-1], y[0], y[-1])

    def cells(self, p: np.ndarray) -> np.ndarray:
        """Occupancy cell (flat index) of positions ``p`` (complex)."""
        i = np.minimum(((p.real - self.x0) / self.cx).astype(np.int64), self.mx - 1)
        j = np.minimum(((p.imag - self.y0) / self.cy).astype(np.int64), self.my - 1)
        return np.maximum(j, 0) * self.mx + np.maximum(i, 0)

    def direction(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit flow direction (bilinear velocity) at ``p`` moved into the box; where defined."""
        nx, ny, V = self.nx, self.ny, self.V
        fi = np.minimum(np.maximum((p.real - self.x0) * (1.0 / self.hx), 0.0), nx - 1)
        fj = np.minimum(np.maximum((p.imag - self.y0) * (1.0 / self.hy), 0.0), ny - 1)
        i = np.minimum(fi.astype(np.int64), nx - 2)
        j = np.minimum(fj.astype(np.int64), ny - 2)
        ti, tj = fi - i, fj - j
        k = j * nx + i
        a = V[k]
        w = a + (V[k + 1] - a) * ti
        c = V[k + nx]
        w += (c + (V[k + nx + 1] - c) * ti - w) * tj
        s = np.abs(w)
        ok = s > 0  # NaN compares False
        s[~ok] = np.inf
        return w / s, ok

    def trace(
        self, seeds: np.ndarray, step: np.ndarray, nsteps: int, occ: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Midpoint-rule paths along the flow direction (where ``step < 0``: against it).

        All paths advance together, at most ``nsteps`` steps of length
        ``|step|`` (one per seed). A path ends where it would leave the box
        (its last point is then on the box), meet no flow, turn by more than
        about 70 degrees in one step (near a stagnation point), enter a cell
        marked in ``occ``, or re-enter a cell it has left (one turn of an eddy).

        Returns:
            The points, ``(nsteps + 1, seeds)`` complex, their cells (same
            shape), both defined up to each path's end only, and the number
            of points of each path.
        """
        x0, x1, y0, y1 = self.box
        n = seeds.size
        pts = np.empty((nsteps + 1, n), dtype=complex)
        cells = np.empty((nsteps + 1, n), dtype=np.int64)
        pts[0] = seeds
        cells[0] = last = self.cells(seeds)
        count = np.ones(n, dtype=np.int64)
        d, ok = self.direction(seeds)
        act, p, d, h, last = np.flatnonzero(ok), seeds[ok], d[ok], step[ok], last[ok]
        ncell = self.mx * self.my
        visited = np.zeros(n * ncell, dtype=bool)
        visited[act * ncell + last] = True
        for k in range(1, nsteps + 1):
            if act.size == 0:
                break
            dm, okm = self.direction(p + 0.5 * h * d)
            q = p + h * np.where(okm, dm, d)
            dq, okq = self.direction(q)
            out = (q.real < x0) | (q.real > x1) | (q.imag < y0) | (q.imag > y1)
            if out.any():  # the last step ends on the box
                po, e = p[out], q[out] - p[out]
                t = np.ones(e.size)
                with np.errstate(divide="ignore", invalid="ignore"):
                    for c_p, c_e, lo, hi in ((po.real, e.real, x0, x1), (po.imag, e.imag, y0, y1)):
                        t = np.minimum(t, np.where(c_e > 0, (hi - c_p) / c_e, 1.0))
                        t = np.minimum(t, np.where(c_e < 0, (lo - c_p) / c_e, 1.0))
                end = po + np.clip(t, 0.0, 1.0) * e
                pts[k, act[out]] = end
                cells[k, act[out]] = self.cells(end)
                count[act[out]] = k + 1
            cq = self.cells(q)
            flat = act * ncell + cq
            # a turn of more than about 70 degrees in one step: a stagnation point
            straight = (d.real * dq.real + d.imag * dq.imag) > 0.3
            good = okq & straight & ~out & ~occ[cq] & ~((cq != last) & visited[flat])
            visited[flat[good]] = True
            ag = act[good]
            pts[k, ag] = q[good]
            cells[k, ag] = cq[good]
            count[ag] = k + 1
            act, p, d, h, last = ag, q[good], dq[good], h[good], cq[good]
        return pts, cells, count


def _streamlines(
    x: np.ndarray,
    y: np.ndarray,
    v: np.ndarray,
    density: float = 1.2,
    maxlength: float = 2.0,
    minlength: float = 0.1,
) -> list[np.ndarray]:
    """Evenly spaced streamlines of a velocity sampled on a regular grid.

    The rules of matplotlib's ``streamplot``, vectorised: the box is divided
    into about ``(30 * density)**2`` square occupancy cells; a line
    starts at the centre of a free cell (the outer ring first, then inwards),
    runs along the flow and against it until it leaves the box, meets no
    flow, enters a cell another line occupies or re-enters one of its own,
    or is ``maxlength`` long each way; shorter than ``minlength`` in all, it
    is dropped (lengths in units of the square root of the box's area; for
    a square, its side, as ``streamplot``'s axes units). Instead of
    one line after another with adaptive steps, the paths of all seeds of
    a pass are integrated together with fixed midpoint steps of half a cell
    (one pass from every third cell, then one from every cell left free),
    and then taken in seed order, each cut where it meets an earlier one.

    Args:
        x: Grid abscissae (evenly spaced, increasing).
        y: Grid ordinates (evenly spaced, increasing).
        v: Velocity ``vx + 1j * vy`` at the grid points (NaN: no flow).
        density: Line density (``streamplot``'s ``density``).
        maxlength: Longest run each way from the seed.
        minlength: Shortest line kept.

    Returns:
        The lines, each ``(points, 2)``.
    """
    size = np.sqrt((x[-1] - x[0]) * (y[-1] - y[0]))
    tr = _Tracer(x, y, v, size / (30.0 * density))
    mx, my = tr.mx, tr.my
    step = 0.5 * min(tr.cx, tr.cy)
    nsteps = int(np.ceil(maxlength * size / step))
    # seeds: the cell centres, from the outer ring inwards (as matplotlib's streamplot)
    ii, jj = (a.ravel() for a in np.meshgrid(np.arange(mx), np.arange(my)))
    ring = np.minimum(np.minimum(ii, mx - 1 - ii), np.minimum(jj, my - 1 - jj))
    order = np.lexsort((np.arctan2(jj - (my - 1) / 2, ii - (mx - 1) / 2), ring))
    ii, jj = ii[order], jj[order]
    seeds = (tr.x0 + (ii + 0.5) * tr.cx) + 1j * (tr.y0 + (jj + 0.5) * tr.cy)
    seed_cell = jj * mx + ii
    occ = np.zeros(mx * my, dtype=bool)
    lines = []

    def stop(c: np.ndarray) -> int:
        """Points kept before the path enters an occupied cell or re-enters its own."""
        change = np.empty(c.size, dtype=bool)
        change[0] = True
        np.not_equal(c[1:], c[:-1], out=change[1:])
        at = np.flatnonzero(change)
        runs = c[at]
        bad = occ[runs]
        if runs.size > 1:  # re-entry: a run's cell is that of an earlier run
            order = np.argsort(runs, kind="stable")
            dup = np.flatnonzero(runs[order[1:]] == runs[order[:-1]])
            bad[order[dup + 1]] = True
        k = np.flatnonzero(bad)
        return c.size if k.size == 0 else int(at[k[0]])

    for stride in (3, 1):
        off = stride // 2
        pick = np.flatnonzero(((ii % stride) == off) & ((jj % stride) == off) & ~occ[seed_cell])
        if pick.size == 0:
            continue
        # forward and backward paths of all the pass's seeds at once
        n = pick.size
        both = np.concatenate([seeds[pick], seeds[pick]])
        pts, cells, count = tr.trace(both, np.repeat([step, -step], n), nsteps, occ.copy())
        for m, s in enumerate(pick):
            if occ[seed_cell[s]]:
                continue
            # forward first; backward then also stops at the forward part's cells
            cf = cells[: count[m], m]
            kf = max(stop(cf), 1)
            occ[cf[:kf]] = True
            cb = cells[1 : count[n + m], n + m]  # it starts in the seed's cell
            leave = np.flatnonzero(cb != seed_cell[s])
            k0 = int(leave[0]) if leave.size else cb.size
            kb = k0 + (stop(cb[k0:]) if k0 < cb.size else 0)
            line = np.concatenate([pts[kb:0:-1, n + m], pts[:kf, m]])
            if np.abs(np.diff(line)).sum() < minlength * size:
                occ[cf[:kf]] = False
                continue
            occ[cb[:kb]] = True
            lines.append(np.c_[line.real, line.imag])
    return lines
