# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The VTK files for ParaView, read back with a VTK reader (meshio): one dataset, every field.

``fluid.pvd`` must open as one dataset holding the velocity, the pressure and
the shear rate, with the solver's values: the Q2 velocity at every node, the
pressure and the shear rate of each cell at its vertices (from compiled UFL
expressions, independent of the numpy evaluation that wrote them). The solid
files hold the fields of their XDMF files. Runs in serial and under
``mpirun -n 2``: every rank writes its piece, rank 0 reads all of them
(:func:`tests.io.common.read_pvd`) and compares with data gathered from all
ranks.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
import numpy as np

from dolfinx import fem
from fsi_dlm import forms
from fsi_dlm.io.output_fields import SOLID_CELL_FIELDS
from fsi_dlm.io.readback import read_h5_fields
from tests.io.common import ROOT, gather, match, read_pvd


def _keys(*arrays: np.ndarray) -> list[tuple]:
    """Rows of coordinates (concatenated side by side) as hashable keys, up to round-off."""
    rows = np.round(np.hstack(arrays), 9) + 0.0  # no -0.0
    return [tuple(r) for r in rows]


def test_fluid_file_is_one_dataset(solver, written, tmp_path):
    """velocity, pressure and shear_rate on one dataset of DG2 cells, equal to the solver's."""
    outdir, paths = written
    fm, V = solver.fluid_mesh, solver.V
    n_cells = fm.topology.index_map(2).size_local
    cells = np.arange(n_cells, dtype=np.int32)
    # in memory: the Q2 velocity at its nodes; each owned cell's midpoint, vertices, and its
    # pressure and shear rate there, from compiled expressions
    X = fem.functionspace(fm, ("DG", 1)).element.interpolation_points  # the vertices
    p_at = fem.Expression(solver.p, X).eval(fm, cells).reshape(n_cells, len(X))
    gamma_at = fem.Expression(forms.shear_rate(solver.v), X).eval(fm, cells)
    gamma_at = gamma_at.reshape(n_cells, len(X))
    xv = fm.geometry.x[fm.geometry.dofmaps[0][:n_cells], :2]  # (cells, 4, 2), basix order
    mid = np.repeat(xv.mean(axis=1), len(X), axis=0)
    corners = gather(mid, xv.reshape(-1, 2), p_at.reshape(-1), gamma_at.reshape(-1))
    n_own = V.dofmap.index_map.size_local
    vel = gather(V.tabulate_dof_coordinates()[:n_own, :2], solver.v.x.array.reshape(-1, 2)[:n_own])
    n_global = fm.topology.index_map(2).size_global
    assert "fluid.pvd" in {p.name for p in paths}
    if not ROOT:
        return
    ((t, data),) = read_pvd(outdir / "fluid.pvd", tmp_path)
    assert t == 0.0
    # one dataset: one cell type, every cell once, the fields on its points
    assert data["cell_type"] == "VTK_LAGRANGE_QUADRILATERAL"
    assert data["cells"].shape == (n_global, 9)  # discontinuous Q2: 9 nodes a cell
    n = len(data["points"])
    pd = data["point_data"]
    assert {"velocity", "pressure", "shear_rate"} <= set(pd)
    assert pd["velocity"].shape == (n, 3) and not pd["velocity"][:, 2].any()
    assert pd["pressure"].shape == pd["shear_rate"].shape == (n,)
    used = np.unique(data["cells"])
    x = data["points"][used, :2]
    # the velocity at every node: the Q2 velocity there
    q2 = dict(zip(_keys(vel[0]), vel[1], strict=True))
    want = np.array([q2[k] for k in _keys(x)])
    scale = np.abs(want).max()
    assert scale > 0
    assert np.allclose(pd["velocity"][used, :2], want, rtol=0, atol=1e-12 * scale)
    # pressure and shear rate at each cell's corners (its first 4 nodes), from that cell
    c = data["cells"][:, :4]
    xc = data["points"][c, :2]  # (cells, 4, 2)
    got_mid = np.repeat(xc.mean(axis=1), 4, axis=0)
    keys = _keys(got_mid, xc.reshape(-1, 2))
    mem = dict(zip(_keys(corners[0], corners[1]), zip(corners[2], corners[3]), strict=True))
    p_want, g_want = np.array([mem[k] for k in keys]).T
    for name, w in (("pressure", p_want), ("shear_rate", g_want)):
        scale = np.abs(w).max()
        assert scale > 0, name
        assert np.allclose(pd[name][c.ravel()], w, rtol=0, atol=1e-10 * scale), name


def test_solid_files_are_datasets(solver, written, tmp_path):
    """solid.pvd and solid_deformed.pvd: the solid's fields, point and cell data, as in XDMF."""
    outdir, paths = written
    W = solver.W
    n_own = W.dofmap.index_map.size_local
    mem = gather(W.tabulate_dof_coordinates()[:n_own, :2], solver.u.x.array.reshape(-1, 2)[:n_own])
    n_cells = solver.solid_mesh.topology.index_map(2).size_global
    assert {"solid.pvd", "solid_deformed.pvd"} <= {p.name for p in paths}
    if not ROOT:
        return
    h5 = read_h5_fields(outdir / "solid.h5")
    h5_mid = h5["geometry"][h5["topology"]].mean(axis=1)
    for stem in ("solid", "solid_deformed"):
        ((_, data),) = read_pvd(outdir / f"{stem}.pvd", tmp_path)
        assert data["cells"].shape == (n_cells, 4)
        pd, cd = data["point_data"], data["cell_data"]
        assert {"displacement", "multiplier", "carries_multiplier"} <= set(pd)
        assert {"solid_pressure", *SOLID_CELL_FIELDS} <= set(cd)
        x = data["points"][:, :2]
        u = pd["displacement"][:, :2]
        x_ref = x - u if stem == "solid_deformed" else x
        # each node once (a node on the boundary of two pieces is in both)
        _, nodes = np.unique(
            np.round(x_ref[data["cells"]].reshape(-1, 2), 10), axis=0, return_index=True
        )
        nodes = data["cells"].ravel()[nodes]
        im, ix = match(mem[0], x_ref[nodes])
        assert np.allclose(u[nodes][ix], mem[1][im], rtol=0, atol=1e-15)
        # the cell fields of the XDMF file, cell by cell (matched by the undeformed midpoints)
        mid = x_ref[data["cells"]].mean(axis=1)
        ih, iv = match(h5_mid, mid)
        for name in ("solid_pressure", *SOLID_CELL_FIELDS):  # ASCII: 16 digits
            w = h5[name][ih]
            assert np.allclose(cd[name][iv], w, rtol=0, atol=1e-14 * np.abs(w).max()), name
    assert np.allclose(cd["deformation_scale"], 1.0)
    assert np.abs(u).max() > 0
