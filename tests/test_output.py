# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The written fields read back with h5py equal the solution in memory; the PNG is a picture.

Runs in serial and under ``mpirun -n 2``: every rank solves and writes, rank 0
reads the files and compares with data gathered from all ranks.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
from pathlib import Path
from xml.etree import ElementTree

from mpi4py import MPI

import h5py
import numpy as np
import pytest

from dolfinx import fem
from fsi_dlm import Parameters, forms
from fsi_dlm.output import FieldSeries, read_h5_fields, render_png, write_fields
from fsi_dlm.solver import DLMSolver

COMM = MPI.COMM_WORLD
ROOT = COMM.rank == 0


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


def test_render_png(written, tmp_path_factory):
    outdir, _ = written
    png = render_png(outdir, outdir / "fig9.png")
    if not ROOT:
        return
    import matplotlib.image as mpimg

    assert png.stat().st_size > 10_000
    img = mpimg.imread(png)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    rgb = img[..., :3]
    assert rgb.std() > 0.1  # not blank
    assert (rgb.mean(axis=2) < 0.95).mean() > 0.3  # a large coloured area, not mostly white
    assert len(np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 200
    assert not list(outdir.glob(".fig9.png.*"))  # no temporary left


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
