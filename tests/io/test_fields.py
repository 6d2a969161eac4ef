# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The written fields read back with h5py equal the solution in memory; the PNG is a picture.

Runs in serial and under ``mpirun -n 2``: every rank solves and writes, rank 0
reads the files and compares with data gathered from all ranks. The derived
fields (evaluated with numpy) are compared with compiled UFL expressions, on
distorted cells too; the drawing helpers (grid sampling, streamlines) with
exact answers; a problem with two solids writes one set of files per solid.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
import io
import json
import sys
from pathlib import Path
from xml.etree import ElementTree

from mpi4py import MPI

import h5py
import numpy as np
import pytest

import ufl
from dolfinx import fem, mesh
from fsi_dlm import forms
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.io import fields as output
from fsi_dlm.io import picture, streamlines
from fsi_dlm.io.fields import FieldSeries, read_h5_fields, render_png, write_fields
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import run_case

COMM = MPI.COMM_WORLD
ROOT = COMM.rank == 0
DEMOS = Path(__file__).resolve().parents[2] / "demos"


def _shared_dir(factory, name: str) -> Path:
    return Path(COMM.bcast(str(factory.mktemp(name)) if ROOT else None, root=0))


def _gather(*arrays):
    """Concatenate per-rank arrays on rank 0 (None elsewhere)."""
    got = COMM.gather(arrays, root=0)
    if not ROOT:
        return None
    return [np.concatenate([g[i] for g in got]) for i in range(len(arrays))]


def _match(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orders ``ia, ib`` with ``a[ia] == b[ib]`` (coordinate rows, up to round-off)."""
    ka, kb = np.round(a, 10), np.round(b, 10)
    ia, ib = np.lexsort(ka.T[::-1]), np.lexsort(kb.T[::-1])
    assert np.allclose(a[ia], b[ib], atol=1e-12, rtol=0)
    return ia, ib


@pytest.fixture(scope="module")
def solver():
    s = DLMSolver(Parameters(fluid=(20, 20), solid=(2, 10), steady=True).validate())
    assert s.run().converged
    return s


@pytest.fixture(scope="module")
def written(solver, tmp_path_factory):
    outdir = _shared_dir(tmp_path_factory, "fields")
    return outdir, write_fields(solver, outdir)


def test_files(written):
    outdir, paths = written
    names = {p.name for p in paths}
    for name in ("fluid", "solid", "solid_deformed", "multipliers"):
        assert {f"{name}.xdmf", f"{name}.h5"} <= names
    if ROOT:
        for p in paths:
            assert p.exists()
            assert p.is_dir() or p.stat().st_size > 0
        assert not list(outdir.glob(".fields-*"))  # the temporary folder is gone
        assert "fluid.h5" in (outdir / "fluid.xdmf").read_text()


def test_solid(solver, written):
    outdir, _ = written
    W, sm = solver.W, solver.solid_mesh
    n_own = W.dofmap.index_map.size_local
    u = solver.u.x.array.reshape(-1, 2)[:n_own]
    umax = COMM.allreduce(float(np.linalg.norm(u, axis=1).max(initial=0.0)), op=MPI.MAX)
    n_nodes = sm.geometry.index_map().size_global
    n_cells = sm.topology.index_map(2).size_global
    mem = _gather(W.tabulate_dof_coordinates()[:n_own, :2], u)
    lam = _gather(solver.lam.x.array.reshape(-1, 2)[:n_own])
    ps = COMM.allreduce(float(np.abs(solver.ps.x.array).max()), op=MPI.MAX)
    if not ROOT:
        return
    x_mem, u_mem = mem
    ref = read_h5_fields(outdir / "solid.h5")
    dfm = read_h5_fields(outdir / "solid_deformed.h5")
    for f in (ref, dfm):
        assert f["geometry"].shape == (n_nodes, 2)
        assert f["topology"].shape == (n_cells, 4)
        assert f["solid_pressure"].shape == (n_cells,)
        assert f["eps11"].shape == (n_cells,)
    assert umax > 0
    assert np.linalg.norm(ref["displacement"], axis=1).max() == pytest.approx(umax, rel=1e-12)
    assert np.abs(ref["solid_pressure"]).max() == pytest.approx(ps, rel=1e-12)
    # undeformed file: node coordinates and displacement equal memory's, node by node
    im, iref = _match(x_mem, ref["geometry"])
    assert np.allclose(ref["displacement"][iref], u_mem[im], rtol=0, atol=1e-15)
    assert np.allclose(ref["multiplier"][iref], lam[0][im], rtol=0, atol=1e-12)
    # deformed file: geometry = reference + displacement (scale 1), in the file's node order
    assert dfm["attrs"]["deformation_scale"] == 1.0
    assert np.allclose(dfm["deformation_scale"], 1.0)
    x_back = dfm["geometry"] - dfm["displacement"]
    im, idf = _match(x_mem, x_back)
    assert np.allclose(dfm["displacement"][idf], u_mem[im], rtol=0, atol=1e-15)
    assert np.allclose(dfm["geometry"][idf], x_mem[im] + u_mem[im], rtol=0, atol=1e-14)
    assert not np.allclose(dfm["geometry"][idf], x_mem[im], rtol=0, atol=1e-12)
    # D set: every node carries a multiplier except those on the clamped base
    mask = ref["carries_multiplier"]
    assert set(np.unique(mask)) <= {0.0, 1.0}
    assert mask.sum() == solver.multipliers.size


def test_multipliers(solver, written):
    outdir, _ = written
    x = solver.multipliers.positions(solver.u)
    nodes = solver.multipliers.nodes
    if not ROOT:
        return
    with h5py.File(outdir / "multipliers.h5", "r") as f:
        assert f["geometry"].shape == (solver.multipliers.size, 2)
        order = np.argsort(nodes)
        assert np.array_equal(f["node"][:], nodes[order])
        assert np.allclose(f["geometry"][:], x[order], rtol=0, atol=1e-14)
        assert np.abs(f["multiplier"][:]).max() > 0
        # every data item the hand-written XDMF names exists, with the stated shape
        root = ElementTree.parse(outdir / "multipliers.xdmf").getroot()
        items = root.iter("DataItem")
        for item in items:
            h5name, dataset = item.text.split(":")
            assert h5name == "multipliers.h5"
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            assert f[dataset].shape == dims


def test_fluid(solver, written):
    outdir, _ = written
    fm, V = solver.fluid_mesh, solver.V
    n_cells = fm.topology.index_map(2).size_local
    cells = np.arange(n_cells, dtype=np.int32)
    # shear rate at the cell vertices from each cell, and at the cell midpoints, from the Expression
    DG1 = fem.functionspace(fm, ("DG", 1))
    gamma = forms.shear_rate(solver.v)
    at_vertices = fem.Expression(gamma, DG1.element.interpolation_points).eval(fm, cells)
    at_mid = fem.Expression(gamma, np.array([[0.5, 0.5]])).eval(fm, cells)
    mid_max = COMM.allreduce(float(at_mid.max(initial=0.0)), op=MPI.MAX)
    xv = fm.geometry.x[fm.geometry.dofmaps[0][:n_cells], :2]  # (cells, 4, 2), basix vertex order
    gathered = _gather(xv.reshape(-1, 2), at_vertices.reshape(-1))
    n_own = V.dofmap.index_map.size_local
    vel = _gather(V.tabulate_dof_coordinates()[:n_own, :2], solver.v.x.array.reshape(-1, 2)[:n_own])
    n_nodes = fm.geometry.index_map().size_global
    if not ROOT:
        return
    f = read_h5_fields(outdir / "fluid.h5")
    assert f["geometry"].shape == (n_nodes, 2)
    assert f["velocity"].shape == (n_nodes, 2)
    assert f["pressure"].shape == (n_nodes,)
    assert f["shear_rate_cell"].shape == (fm.topology.index_map(2).size_global,)
    assert f["shear_rate_cell"].max() == pytest.approx(mid_max, rel=1e-12)
    # vertex average of the cell-wise values, computed here from the gathered pairs
    xs, gs = gathered
    keys, inv = np.unique(np.round(xs, 10), axis=0, return_inverse=True)
    avg = np.bincount(inv.ravel(), gs) / np.bincount(inv.ravel())
    ik, ifile = _match(keys, f["geometry"])
    assert np.allclose(f["shear_rate"][ifile], avg[ik], rtol=1e-12, atol=1e-12)
    assert f["shear_rate"].max() == pytest.approx(avg.max(), rel=1e-12)
    # vertex velocity: the Q2 dofs at the vertices
    xq, vq = vel
    kq = np.round(xq, 10)
    on_vertex = np.isin(kq.view([("", kq.dtype)] * 2), keys.view([("", keys.dtype)] * 2)).ravel()
    iq, ifile = _match(xq[on_vertex], f["geometry"])
    assert np.allclose(f["velocity"][ifile], vq[on_vertex][iq], rtol=0, atol=1e-12)
    assert np.abs(f["velocity"][:, 0]).max() > 0


def test_writing_compiles_nothing(solver, tmp_path_factory, monkeypatch):
    """write_fields and a time series step need no form compilation (a cold JIT cache is free)."""
    import dolfinx.jit

    def refuse(*args, **kwargs):
        raise AssertionError("form compilation while writing")

    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", refuse)
    outdir = _shared_dir(tmp_path_factory, "nojit")
    write_fields(solver, outdir)
    with FieldSeries(solver, outdir, every=1) as series:
        assert series.write(1)


def _png_pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG" and im.mode == "RGB"
        return np.asarray(im)


def test_render_png(written, tmp_path_factory):
    """The picture's size is the fixed layout's; the bar is grey, the fluid coloured."""
    outdir, _ = written
    png = render_png(outdir, outdir / "fig9.png")
    if not ROOT:
        return
    img = _png_pixels(png).astype(int)
    # the layout for the unit square (picture.py, _layout): 7.1 in x (0.7 + 5 + 0.65) in at
    # 120 dpi, the axes 5 in x 5 in (600 px) at (0.5 (7.1 - 5 - 1.3 + 0.8) in, 0.7 in)
    assert img.shape == (762, 852, 3)
    x0, y0, n = 96, 84, 600

    def px(x, y):  # the pixel of a point of the domain [0, 1]^2
        return img[y0 + round((1 - y) * n), x0 + round(x * n)]

    # the bar (x 0.4..0.6, y 0..0.5; displacement exaggerated to 5 % of its width):
    # its inner part is uniformly the solids' grey
    inner = img[
        y0 + round(0.6 * n) : y0 + round(0.9 * n), x0 + round(0.45 * n) : x0 + round(0.55 * n)
    ]
    assert np.all(inner == 191)
    # the fluid: far from the bar, the pixels are saturated colours of the turbo scale
    # (at most a few are white streamlines and arrowheads, or their smoothed edges)
    fluid = img[y0 + 5 : y0 + round(0.3 * n), x0 + 5 : x0 + n - 5].reshape(-1, 3)
    colourful = fluid.max(axis=1) - fluid.min(axis=1) > 60
    assert colourful.mean() > 0.75
    assert (fluid.min(axis=1) > 230).mean() > 0.02  # but streamlines there are
    # the colour bar's lowest band is turbo's first colour, its top (the colour above
    # the last level) the last: 0x30123b and 0x7a0402
    cx = x0 + n + round(0.15 * 120) + 13
    assert list(img[y0 + n - 10, cx]) == [0x30, 0x12, 0x3B]
    assert list(img[y0 + 20, cx]) == [0x7A, 0x04, 0x02]
    # around the picture: white margins with black text (title, labels, ticks)
    margin = img[: y0 - 40, :]
    assert (margin.min(axis=2) > 250).mean() > 0.8 and (margin.max(axis=2) < 60).any()
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    assert not list(outdir.glob(".fig9.png.*"))  # no temporary left
    assert px(0.5, 0.25).tolist() == [191, 191, 191]


def test_band_colours_are_matplotlib_turbo():
    """The embedded scale is matplotlib's turbo at the 25 levels of the picture."""
    import matplotlib

    turbo = matplotlib.colormaps["turbo"](np.linspace(0.0, 1.0, 25))[:, :3]
    assert np.array_equal(picture._band_colours(), (turbo * 255).astype(np.uint8))


def test_inside_polygon_as_matplotlib():
    """The point-in-polygon test agrees with matplotlib's Path on a non-convex polygon."""
    from matplotlib.path import Path as MplPath

    t = np.linspace(0, 2 * np.pi, 11)[:-1]
    r = np.where(np.arange(10) % 2, 0.4, 1.0)  # a five-pointed star
    star = np.c_[r * np.cos(t), r * np.sin(t)]
    star = np.vstack([star, star[:1]])
    pts = np.random.default_rng(3).uniform(-1.1, 1.1, (4000, 2))
    got = picture._inside(pts, star)
    assert np.array_equal(got, MplPath(star).contains_points(pts))
    assert 0.1 < got.mean() < 0.5
    # with a margin, the points close to an edge are outside: the vertices, edge midpoints
    mids = 0.5 * (star[:-1] + star[1:])
    assert not picture._inside(np.vstack([star, mids]), star, 1e-9).any()
    assert np.array_equal(picture._inside(pts, star, 1e-9), got)  # none of these is that close


def test_ticks_as_matplotlib():
    """Tick positions are those of matplotlib's default locator (MaxNLocator, 1-2-2.5-5-10)."""
    from matplotlib.ticker import MaxNLocator

    for a, b, n in ((0, 1, 9), (-1, 1, 9), (-0.5, 0.5, 9), (0, 2.5, 7), (-1.2, 3.7, 9)):
        want = MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]).tick_values(a, b)
        want = want[(want >= a - 1e-12) & (want <= b + 1e-12)]
        ticks, labels = picture._ticks(a, b, n)
        assert np.allclose(ticks, want, rtol=0, atol=1e-12)
        assert [float(s) for s in labels] == pytest.approx(list(want), abs=1e-12)
        assert len({len(s.partition(".")[2]) for s in labels}) == 1  # all with the same decimals
    assert picture._ticks(-1, 1, 9)[1][:2] == ["-1.00", "-0.75"]


def test_png_writer_round_trip():
    """The PNG writer's bytes decode (Pillow) to the same pixels."""
    from PIL import Image

    rgb = np.random.default_rng(0).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    rgb[:10] = 255
    data = picture._png(rgb)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(io.BytesIO(data)) as im:
        assert im.size == (53, 37) and im.mode == "RGB"
        assert np.array_equal(np.asarray(im), rgb)


def test_run_output_imports_no_matplotlib(tmp_path_factory, monkeypatch):
    """A run's output (XDMF, VTX, PNG) works with matplotlib made unimportable."""
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, name, None)  # "import matplotlib..." now raises
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    outdir = _shared_dir(tmp_path_factory, "no_mpl")
    params = Parameters(fluid=(12, 12), solid=(2, 6), steady=True).validate()
    summary = run_case(params, outdir, COMM, checkpoint_every=0)
    assert summary["converged"]
    assert not [m for m, mod in sys.modules.items() if "matplotlib" in m and mod is not None]
    if ROOT:
        img = _png_pixels(outdir / "shear_rate.png")
        assert img.shape == (762, 852, 3) and img.std() > 30


def test_render_missing_files(tmp_path_factory):
    empty = _shared_dir(tmp_path_factory, "empty")
    with pytest.raises(RuntimeError, match=r"fluid\.h5"):
        render_png(empty, empty / "x.png")


def test_series(solver, tmp_path_factory):
    outdir = _shared_dir(tmp_path_factory, "series")
    with pytest.raises(ValueError, match="every"):
        FieldSeries(solver, outdir, 0)
    with FieldSeries(solver, outdir, every=2) as series:
        assert [series.write(k) for k in (1, 2, 3, 4, 4)] == [False, True, False, True, False]
        series(solver, 6, 0.0)
    series.close()  # twice is fine
    if not ROOT:
        return
    dt = solver.params.dt
    f = read_h5_fields(outdir / "series_solid.h5", ["displacement"])
    assert f["geometry"].shape[0] == solver.solid_mesh.geometry.index_map().size_global
    with h5py.File(outdir / "series_fluid.h5", "r") as h:
        times = sorted(float(k.replace("_", ".", 1)) for k in h["Function/velocity"].keys())
    assert times == pytest.approx([2 * dt, 4 * dt, 6 * dt])
    with h5py.File(outdir / "series_solid.h5", "r") as h:
        assert len(h["Function/eps12"].keys()) == 3
    assert (outdir / "series_fluid.xdmf").read_text().count("<Time ") >= 3


def _local_cells(msh) -> np.ndarray:
    imap = msh.topology.index_map(msh.topology.dim)
    return np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)


def test_solid_cell_fields_equal_expressions(solver):
    """Strain and stress cell values (numpy) equal the UFL expressions at the cell midpoints."""
    fields = output._Fields(solver)
    fields.update()
    (sf,) = fields.solids
    eps = forms.strain(solver.u)
    sigma = -solver.ps * ufl.Identity(2) + 2 * solver.mu * eps
    comps = [eps[0, 0], eps[1, 1], eps[0, 1], sigma[0, 0], sigma[1, 1], sigma[0, 1]]
    S0 = sf.S0
    expr = fem.Expression(ufl.as_vector(comps), S0.element.interpolation_points)
    cells = _local_cells(S0.mesh)
    want = expr.eval(S0.mesh, cells).reshape(cells.size, 6)
    d0 = S0.dofmap.list[cells, 0]
    scale = COMM.allreduce(float(np.abs(want).max(initial=0.0)), op=MPI.MAX)
    assert scale > 0
    for k, name in enumerate(output.SOLID_CELL_FIELDS):
        got = sf.cell[name].x.array[d0]
        assert np.allclose(got, want[:, k], rtol=0, atol=1e-12 * scale), name


def test_gradients_on_distorted_cells():
    """The numpy gradient equals UFL's on non-affine quadrilaterals (Q2 and Q1 vectors)."""
    msh = mesh.create_unit_square(COMM, 6, 5, mesh.CellType.quadrilateral)
    x = msh.geometry.x
    # a smooth map of the coordinates: the same on every rank, boundary kept
    x[:, 0] += 0.06 * np.sin(np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1])
    x[:, 1] += 0.05 * np.sin(2 * np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])
    X = np.array([[0.0, 0.0], [1.0, 0.3], [0.2, 0.9], [0.5, 0.5]])
    cells = _local_cells(msh)
    for degree in (2, 1):
        V = fem.functionspace(msh, ("Lagrange", degree, (2,)))
        u = fem.Function(V)
        u.interpolate(lambda p: np.vstack([p[0] ** 2 * p[1] + np.sin(p[1]), p[0] - p[1] ** 3]))
        got = output._sym_grad(u, X)
        want = fem.Expression(forms.strain(u), X).eval(msh, cells).reshape(got.shape)
        assert np.allclose(got, want, rtol=0, atol=1e-12), degree
        gamma = fem.Expression(forms.shear_rate(u), X).eval(msh, cells).reshape(got.shape[:2])
        assert np.allclose(np.sqrt(2 * np.einsum("cqij,cqij->cq", got, got)), gamma, atol=1e-12)
    # an element with dof transformations goes through a compiled expression
    N = fem.Function(fem.functionspace(msh, ("N1curl", 1)))
    N.interpolate(lambda p: np.vstack([p[1], -p[0] + p[0] * p[1]]))
    got = output._sym_grad(N, X)
    want = fem.Expression(forms.strain(N), X).eval(msh, cells).reshape(got.shape)
    assert np.allclose(got, want, rtol=0, atol=1e-12)


def test_raster_samples_linear_fields_exactly():
    """Grid points inside the triangles get the linear interpolant; outside, NaN."""
    # an L-shaped domain of distorted quadrilaterals: [0, 2] x [0, 1] without [1, 2] x [0.5, 1]
    gx, gy = np.meshgrid(np.linspace(0, 2, 9), np.linspace(0, 1, 5))
    xy = np.c_[gx.ravel(), gy.ravel()]
    xy[:, 0] += 0.04 * np.sin(3 * xy[:, 1]) * (xy[:, 0] > 0) * (xy[:, 0] < 2)
    quads = np.array(
        [
            [j * 9 + i, j * 9 + i + 1, (j + 1) * 9 + i + 1, (j + 1) * 9 + i]
            for j in range(4)
            for i in range(8)
            if not (i >= 4 and j >= 2)
        ]
    )
    tris = picture._triangles(quads)
    assert tris.shape == (2 * len(quads), 3)
    x, y = np.linspace(-0.1, 2.1, 45), np.linspace(-0.05, 1.05, 23)
    owner, lam = streamlines._raster(xy, tris, x, y)
    f = 2.0 * xy[:, 0] - 3.0 * xy[:, 1] + 0.5
    got = streamlines._sample(owner, lam, tris, f).reshape(y.size, x.size)
    px, py = np.meshgrid(x, y)
    inside = (px >= 0) & (py >= 0) & (py <= 1) & ((px <= 1) | (py <= 0.5))
    edge = (np.abs(px - 1) < 0.1) & (py > 0.45)  # near the distorted edges of the notch
    edge |= (px < 0.1) | (px > 1.9) | (py < 0.01) | (py > 0.99)
    assert np.all(np.isnan(got[~inside & ~edge]))
    ok = inside & ~edge
    assert np.allclose(got[ok], (2.0 * px - 3.0 * py + 0.5)[ok], rtol=0, atol=1e-12)
    # vector values too
    g2 = streamlines._sample(owner, lam, tris, np.c_[f, -f]).reshape(y.size, x.size, 2)
    assert np.allclose(g2[ok, 1], -got[ok], rtol=0, atol=1e-12)


def _grid_velocity(fn, n=60):
    x, y = np.linspace(0, 1, n), np.linspace(0, 1, n)
    X, Y = np.meshgrid(x, y)
    return x, y, fn(X, Y)


def test_streamlines_of_uniform_flow():
    """A uniform flow: straight lines across the box, evenly spaced, one per cell row."""
    x, y, v = _grid_velocity(lambda X, Y: np.ones_like(X) + 0j)
    lines = streamlines._streamlines(x, y, v, density=1.0)
    heights = []
    for line in lines:
        assert np.ptp(line[:, 1]) < 1e-12  # straight, horizontal
        assert line[0, 0] == pytest.approx(0.0, abs=1e-12)
        assert line[-1, 0] == pytest.approx(1.0, abs=1e-12)  # ends on the box
        heights.append(line[0, 1])
    assert np.allclose(np.sort(heights), (np.arange(30) + 0.5) / 30)
    # no flow in the left half: the lines start at its edge
    v[:, x < 0.5] = np.nan
    for line in streamlines._streamlines(x, y, v, density=1.0):
        assert line[:, 0].min() >= 0.5 - 1e-12


def test_streamlines_of_a_vortex_close_once():
    """A rigid rotation: every line stays on its circle and ends after one turn at most."""
    x, y, v = _grid_velocity(lambda X, Y: -(Y - 0.5) + 1j * (X - 0.5), n=81)
    lines = streamlines._streamlines(x, y, v, density=0.8)
    full = 0
    for line in lines:
        r = np.hypot(line[:, 0] - 0.5, line[:, 1] - 0.5)
        if r.max() > 0.48 or r.mean() < 0.07:  # cut by the box; or a few steps round
            continue
        assert np.ptp(r) < 0.02 * r.mean()
        turn = np.ptp(np.unwrap(np.arctan2(line[:, 1] - 0.5, line[:, 0] - 0.5)))
        assert turn < 2 * np.pi + 0.5  # no circle drawn twice
        full += turn > 1.5 * np.pi
    assert full >= 4  # the first lines are whole circles


@pytest.fixture(scope="module")
def two_bars():
    p = Parameters(problem=str(DEMOS / "two_bars.py"), fluid=(16, 16), solid_h=0.1, steady=True)
    s = DLMSolver(p.validate())
    assert s.run().converged
    return s


def test_several_solids(two_bars, tmp_path_factory):
    """One set of files per solid, named after it; the series too; the picture draws both."""
    s = two_bars
    names = [b.name for b in s.solids]
    assert names == ["upstream", "downstream"]
    outdir = _shared_dir(tmp_path_factory, "two")
    written = {p.name for p in write_fields(s, outdir)}
    for name in names:
        for stem in (f"solid_{name}", f"solid_{name}_deformed", f"multipliers_{name}"):
            assert {f"{stem}.xdmf", f"{stem}.h5"} <= written
    assert not written & {"solid.xdmf", "solid_deformed.xdmf", "multipliers.xdmf"}
    counts = [b.multipliers.size for b in s.solids]
    nodes = [b.W.dofmap.index_map.size_global for b in s.solids]
    umax = [
        COMM.allreduce(float(np.abs(b.u.x.array).max(initial=0.0)), op=MPI.MAX) for b in s.solids
    ]
    render_png(outdir, outdir / "two.png")
    with FieldSeries(s, outdir, every=1) as series:
        assert [p.name for p in series.paths] == [
            "series_fluid.xdmf",
            *(f"series_solid_{n}.xdmf" for n in names),
        ]
        series.write(1)
    if not ROOT:
        return
    with h5py.File(outdir / "fluid.h5", "r") as f:
        assert json.loads(f.attrs["solids"]) == [f"solid_{n}_deformed.h5" for n in names]
    for name, count, n, um in zip(names, counts, nodes, umax, strict=True):
        ref = read_h5_fields(outdir / f"solid_{name}.h5")
        dfm = read_h5_fields(outdir / f"solid_{name}_deformed.h5")
        assert ref["attrs"]["solid"] == dfm["attrs"]["solid"] == name
        assert ref["geometry"].shape == (n, 2)
        assert np.abs(ref["displacement"]).max() == pytest.approx(um, rel=1e-12)
        assert np.allclose(dfm["geometry"] - dfm["displacement"], ref["geometry"], atol=1e-14)
        assert f"solid_{name}_deformed" in (outdir / f"solid_{name}_deformed.xdmf").read_text()
        with h5py.File(outdir / f"multipliers_{name}.h5", "r") as f:
            assert f["geometry"].shape == (count, 2)
        assert f'Name="multipliers_{name}"' in (outdir / f"multipliers_{name}.xdmf").read_text()
        g = read_h5_fields(outdir / f"series_solid_{name}.h5", ["displacement"])
        assert g["geometry"].shape == (n, 2)
    img = _png_pixels(outdir / "two.png").astype(int)
    assert img.shape == (762, 852, 3)
    # both bars are drawn: the middle of each (x 0.3 and 0.7, a third of its height) is grey
    for x, h in ((0.3, 0.5), (0.7, 0.3)):
        assert img[84 + round((1 - h / 3) * 600), 96 + round(x * 600)].tolist() == [191] * 3
