# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Manufactured-solution convergence of the project's own forms and element pairs.

Stokes with :func:`fsi_dlm.forms.stokes_blocks` on vector Q2 / DPC1 (the
fluid pair) and incompressible elasticity with
:func:`fsi_dlm.forms.elasticity_blocks` on vector Q1 / DG0 (the solid pair).
The exact fields are divergence free; the body force is ``-div(sigma)`` of the
exact solution. The velocity (displacement) is imposed on three sides and the
exact traction ``sigma n`` on the right side ``x = 1``, which fixes the pressure
(no null space, no checkerboard mode of Q1-P0).
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

from mpi4py import MPI

import numpy as np
import pytest

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem, mesh

from fsi_dlm.forms import elasticity_blocks, stokes_blocks

QDEG = 8  # quadrature degree of the right-hand side and the error integrals


def _exact(x: ufl.SpatialCoordinate) -> tuple[ufl.core.expr.Expr, ufl.core.expr.Expr]:
    """A divergence-free velocity (the curl of a stream function) and a pressure."""
    pi = ufl.pi
    psi = ufl.sin(pi * x[0]) * ufl.sin(pi * x[1]) * ufl.exp(x[0])
    u = ufl.as_vector([psi.dx(1), -psi.dx(0)])
    p = ufl.cos(pi * x[0]) * ufl.sin(2 * x[1]) + x[0] * x[1]
    return u, p


def _solve(n: int, velocity: tuple, pressure: object, blocks, name: str) -> dict[str, float]:
    """Solve the manufactured problem on an ``n x n`` mesh of the unit square.

    Returns the global L2 and H1-seminorm errors of the velocity and the L2
    error of the pressure.
    """
    comm = MPI.COMM_WORLD
    msh = mesh.create_rectangle(
        comm, [np.array([0.0, 0.0]), np.array([1.0, 1.0])], [n, n], mesh.CellType.quadrilateral
    )
    V = fem.functionspace(msh, velocity)
    Q = fem.functionspace(msh, pressure)
    coef = fem.Constant(msh, default_scalar_type(0.7))
    a_vv, a_vp, a_pv = blocks(V, Q, coef)

    x = ufl.SpatialCoordinate(msh)
    u_ex, p_ex = _exact(x)
    sigma = 2 * coef * ufl.sym(ufl.grad(u_ex)) - p_ex * ufl.Identity(2)
    f = -ufl.div(sigma)
    w = ufl.TestFunction(V)
    q = ufl.TestFunction(Q)

    fdim = msh.topology.dim - 1
    right = 1
    facets = mesh.locate_entities_boundary(msh, fdim, lambda x: np.isclose(x[0], 1.0))
    tags = mesh.meshtags(msh, fdim, facets, np.full(facets.size, right, dtype=np.int32))
    md = {"quadrature_degree": QDEG}
    dx = ufl.dx(metadata=md)
    ds = ufl.Measure("ds", domain=msh, subdomain_data=tags, metadata=md)
    nrm = ufl.FacetNormal(msh)
    L_v = ufl.inner(f, w) * dx + ufl.inner(sigma * nrm, w) * ds(right)
    L_p = fem.Constant(msh, default_scalar_type(0.0)) * q * ufl.dx

    dirichlet = mesh.locate_entities_boundary(
        msh, fdim, lambda x: np.isclose(x[0], 0.0) | np.isclose(x[1], 0.0) | np.isclose(x[1], 1.0)
    )
    u_bc = fem.Function(V)
    u_bc.interpolate(fem.Expression(u_ex, V.element.interpolation_points))
    bc = fem.dirichletbc(u_bc, fem.locate_dofs_topological(V, fdim, dirichlet))

    uh, ph = fem.Function(V), fem.Function(Q)
    problem = dolfinx.fem.petsc.LinearProblem(
        [[a_vv, a_vp], [a_pv, None]],
        [L_v, L_p],
        bcs=[bc],
        u=[uh, ph],
        kind="mpi",
        petsc_options_prefix=f"mms_{name}_{n}_",
        petsc_options={
            "ksp_type": "preonly",
            "pc_type": "lu",
            "pc_factor_mat_solver_type": "mumps",
            "ksp_error_if_not_converged": True,
        },
    )
    problem.solve()
    assert problem.solver.getConvergedReason() > 0

    def norm(expr: ufl.core.expr.Expr) -> float:
        local = fem.assemble_scalar(fem.form(ufl.inner(expr, expr) * dx))
        return float(np.sqrt(comm.allreduce(local, op=MPI.SUM)))

    errors = {
        "u_L2": norm(uh - u_ex),
        "u_H1": norm(ufl.grad(uh - u_ex)),
        "p_L2": norm(ph - p_ex),
    }
    problem.solver.destroy()
    return errors


def _rates(ns: list[int], errs: list[dict[str, float]]) -> dict[str, float]:
    h = 1.0 / np.asarray(ns, dtype=float)
    return {k: float(np.polyfit(np.log(h), np.log([e[k] for e in errs]), 1)[0]) for k in errs[0]}


def _report(name: str, ns: list[int], errs: list[dict[str, float]], rates: dict[str, float]):
    if MPI.COMM_WORLD.rank == 0:
        for n, e in zip(ns, errs, strict=True):
            print(f"{name} n={n:3d} " + " ".join(f"{k}={v:.3e}" for k, v in e.items()))
        print(f"{name} rates " + " ".join(f"{k}={v:.3f}" for k, v in rates.items()))


def test_stokes_q2_p1disc():
    """Q2 / DPC1 Stokes: velocity L2 ~ h^3, H1 ~ h^2, pressure L2 ~ h^2."""
    ns = [8, 16, 32]
    Qel = basix.ufl.element("DPC", "quadrilateral", 1)
    errs = [_solve(n, ("Lagrange", 2, (2,)), Qel, stokes_blocks, "stokes") for n in ns]
    rates = _rates(ns, errs)
    _report("stokes Q2-P1disc", ns, errs, rates)
    assert rates["u_L2"] == pytest.approx(3.0, abs=0.25)
    assert rates["u_H1"] == pytest.approx(2.0, abs=0.25)
    assert rates["p_L2"] == pytest.approx(2.0, abs=0.25)


def test_elasticity_q1_p0():
    """Q1 / DG0 incompressible elasticity: displacement L2 ~ h^2, H1 ~ h."""
    ns = [8, 16, 32]
    errs = [_solve(n, ("Lagrange", 1, (2,)), ("DG", 0), elasticity_blocks, "elast") for n in ns]
    rates = _rates(ns, errs)
    _report("elasticity Q1-P0", ns, errs, rates)
    assert rates["u_L2"] == pytest.approx(2.0, abs=0.25)
    assert rates["u_H1"] == pytest.approx(1.0, abs=0.25)
    # Q1-P0 is not uniformly inf-sup stable; the pressure still converges here.
    assert rates["p_L2"] > 0.75
