# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The derived fields (evaluated with numpy) equal compiled UFL expressions, on distorted cells too.

Runs in serial and under ``mpirun -n 2`` (every rank checks its cells).
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
from mpi4py import MPI

import numpy as np

import ufl
from dolfinx import fem, mesh
from fsi_dlm import forms
from fsi_dlm.io import output_fields
from tests.io.common import COMM, local_cells


def test_solid_cell_fields_equal_expressions(solver):
    """Strain and stress cell values (numpy) equal the UFL expressions at the cell midpoints."""
    fields = output_fields.OutputFields(solver)
    fields.update()
    (sf,) = fields.solids
    eps = forms.strain(solver.u)
    sigma = -solver.ps * ufl.Identity(2) + 2 * solver.mu * eps
    comps = [eps[0, 0], eps[1, 1], eps[0, 1], sigma[0, 0], sigma[1, 1], sigma[0, 1]]
    S0 = sf.S0
    expr = fem.Expression(ufl.as_vector(comps), S0.element.interpolation_points)
    cells = local_cells(S0.mesh)
    want = expr.eval(S0.mesh, cells).reshape(cells.size, 6)
    d0 = S0.dofmap.list[cells, 0]
    scale = COMM.allreduce(float(np.abs(want).max(initial=0.0)), op=MPI.MAX)
    assert scale > 0
    for k, name in enumerate(output_fields.SOLID_CELL_FIELDS):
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
    cells = local_cells(msh)
    for degree in (2, 1):
        V = fem.functionspace(msh, ("Lagrange", degree, (2,)))
        u = fem.Function(V)
        u.interpolate(lambda p: np.vstack([p[0] ** 2 * p[1] + np.sin(p[1]), p[0] - p[1] ** 3]))
        got = output_fields.sym_grad(u, X)
        want = fem.Expression(forms.strain(u), X).eval(msh, cells).reshape(got.shape)
        assert np.allclose(got, want, rtol=0, atol=1e-12), degree
        gamma = fem.Expression(forms.shear_rate(u), X).eval(msh, cells).reshape(got.shape[:2])
        assert np.allclose(np.sqrt(2 * np.einsum("cqij,cqij->cq", got, got)), gamma, atol=1e-12)
    # an element with dof transformations goes through a compiled expression
    N = fem.Function(fem.functionspace(msh, ("N1curl", 1)))
    N.interpolate(lambda p: np.vstack([p[1], -p[0] + p[0] * p[1]]))
    got = output_fields.sym_grad(N, X)
    want = fem.Expression(forms.strain(N), X).eval(msh, cells).reshape(got.shape)
    assert np.allclose(got, want, rtol=0, atol=1e-12)
