# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The written field files read back with h5py equal the solution in memory.

Runs in serial and under ``mpirun -n 2``: every rank solves and writes, rank 0
reads the files and compares with data gathered from all ranks; a problem
with two solids writes one set of files per solid. The VTK files for ParaView
are read back in ``test_paraview.py``.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
import json
import sys
from xml.etree import ElementTree

from mpi4py import MPI

import h5py
import numpy as np
import pytest

from dolfinx import fem
from fsi_dlm import forms
from fsi_dlm.io.fields import write_fields
from fsi_dlm.io.picture import render_png
from fsi_dlm.io.readback import read_h5_fields
from fsi_dlm.io.series import FieldSeries
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import run_case
from tests.io.common import COMM, ROOT, gather, match, png_pixels, read_pvd, shared_dir


def test_files(written):
    outdir, paths = written
    names = {p.name for p in paths}
    for name in ("fluid", "solid", "solid_deformed", "multipliers"):
        assert {f"{name}.xdmf", f"{name}.h5"} <= names
    for name in ("fluid", "solid", "solid_deformed"):  # VTK: a collection, a time, the pieces
        pieces = {f"{name}_p{r}_000000.vtu" for r in range(COMM.size)}
        assert {f"{name}.pvd", f"{name}000000.pvtu", *pieces} <= names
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
    mem = gather(W.tabulate_dof_coordinates()[:n_own, :2], u)
    lam = gather(solver.lam.x.array.reshape(-1, 2)[:n_own])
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
    im, iref = match(x_mem, ref["geometry"])
    assert np.allclose(ref["displacement"][iref], u_mem[im], rtol=0, atol=1e-15)
    assert np.allclose(ref["multiplier"][iref], lam[0][im], rtol=0, atol=1e-12)
    # deformed file: geometry = reference + displacement (scale 1), in the file's node order
    assert dfm["attrs"]["deformation_scale"] == 1.0
    assert np.allclose(dfm["deformation_scale"], 1.0)
    x_back = dfm["geometry"] - dfm["displacement"]
    im, idf = match(x_mem, x_back)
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
    gathered = gather(xv.reshape(-1, 2), at_vertices.reshape(-1))
    n_own = V.dofmap.index_map.size_local
    vel = gather(V.tabulate_dof_coordinates()[:n_own, :2], solver.v.x.array.reshape(-1, 2)[:n_own])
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
    ik, ifile = match(keys, f["geometry"])
    assert np.allclose(f["shear_rate"][ifile], avg[ik], rtol=1e-12, atol=1e-12)
    assert f["shear_rate"].max() == pytest.approx(avg.max(), rel=1e-12)
    # vertex velocity: the Q2 dofs at the vertices
    xq, vq = vel
    kq = np.round(xq, 10)
    on_vertex = np.isin(kq.view([("", kq.dtype)] * 2), keys.view([("", keys.dtype)] * 2)).ravel()
    iq, ifile = match(xq[on_vertex], f["geometry"])
    assert np.allclose(f["velocity"][ifile], vq[on_vertex][iq], rtol=0, atol=1e-12)
    assert np.abs(f["velocity"][:, 0]).max() > 0


def test_writing_compiles_nothing(solver, tmp_path_factory, monkeypatch):
    """write_fields and a time series step need no form compilation (a cold JIT cache is free)."""
    import dolfinx.jit

    def refuse(*args, **kwargs):
        raise AssertionError("form compilation while writing")

    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", refuse)
    outdir = shared_dir(tmp_path_factory, "nojit")
    write_fields(solver, outdir)
    with FieldSeries(solver, outdir, every=1) as series:
        assert series.write(1)


def test_run_output_imports_no_matplotlib(tmp_path_factory, monkeypatch, tmp_path):
    """A run's output (XDMF, VTK, VTX, PNG) works with matplotlib made unimportable."""
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, name, None)  # "import matplotlib..." now raises
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    outdir = shared_dir(tmp_path_factory, "no_mpl")
    params = Parameters(fluid=(12, 12), solid=(2, 6), steady=True).validate()
    summary = run_case(params, outdir, COMM, checkpoint_every=0)
    assert summary["converged"]
    assert not [m for m, mod in sys.modules.items() if "matplotlib" in m and mod is not None]
    if ROOT:
        img = png_pixels(outdir / "shear_rate.png")
        assert img.shape == (762, 852, 3) and img.std() > 30
        ((_, fluid),) = read_pvd(outdir / "fluid.pvd", tmp_path)  # the file for ParaView
        assert {"velocity", "pressure", "shear_rate"} <= set(fluid["point_data"])


def test_several_solids(two_bars, tmp_path_factory):
    """One set of files per solid, named after it; the series too; the picture draws both."""
    s = two_bars
    names = [b.name for b in s.solids]
    assert names == ["upstream", "downstream"]
    outdir = shared_dir(tmp_path_factory, "two")
    written = {p.name for p in write_fields(s, outdir)}
    for name in names:
        for stem in (f"solid_{name}", f"solid_{name}_deformed", f"multipliers_{name}"):
            assert {f"{stem}.xdmf", f"{stem}.h5"} <= written
        assert {f"solid_{name}.pvd", f"solid_{name}_deformed.pvd"} <= written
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
        assert [p.name for p in series.vtk_paths] == [
            "series_fluid.pvd",
            *(f"series_solid_{n}.pvd" for n in names),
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
    img = png_pixels(outdir / "two.png").astype(int)
    assert img.shape == (762, 852, 3)
    # both bars are drawn: the middle of each (x 0.3 and 0.7, a third of its height) is grey
    for x, h in ((0.3, 0.5), (0.7, 0.3)):
        assert img[84 + round((1 - h / 3) * 600), 96 + round(x * 600)].tolist() == [191] * 3
