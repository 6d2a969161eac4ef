import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
#
# Steady Oldroyd-B (fsi_dlm.reference.viscoelastic): exact plane Poiseuille flow at Wi = 0.5 and 1
# on two meshes, Wi = 0 is the Taylor-Hood Stokes problem, the Newtonian drag factor of
# the confined cylinder (132.36), and serial == parallel. Serial and mpirun -n 2.

import math

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import pytest

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import fem
from fsi_dlm.reference.channel_meshes import (
    CYLINDER,
    INLET,
    OUTLET,
    SYMMETRY,
    WALL,
    channel_mesh,
    confined_cylinder_mesh,
)
from fsi_dlm.reference.viscoelastic import OldroydB, SteadyOldroydB, poiseuille

CHANNEL = OldroydB(eta_s=0.59, eta_p=0.41, U=1.0, H=1.0, R=1.0)
CYLINDER_FLUID = OldroydB(eta_s=0.59, eta_p=0.41, U=1.0, H=2.0, R=1.0)
H_COARSE = 0.2  # mesh size at the cylinder of the test mesh (479 cells, half channel)


def _norm(expr, msh) -> float:
    dx = ufl.dx(domain=msh, metadata={"quadrature_degree": 8})
    local = fem.assemble_scalar(fem.form(ufl.inner(expr, expr) * dx))
    return math.sqrt(msh.comm.allreduce(local, op=MPI.SUM))


def _poiseuille_errors(ny: int, wis: list[float]) -> dict[float, tuple[float, float]]:
    """Relative L2 errors (velocity, polymer stress) at each Wi on [0, 1] x [-1, 1]."""
    msh, facets = channel_mesh(MPI.COMM_WORLD, 1.0, 1.0, ny // 8, ny)
    solver = SteadyOldroydB(msh, facets, CHANNEL)
    y = ufl.SpatialCoordinate(msh)[1]
    out = {}
    for Wi in wis:
        solver.continuation([Wi])
        v, _, tau, _ = solver.fields()
        lam, eta_p = CHANNEL.relaxation_time(Wi), CHANNEL.eta_p
        du = -3.0 * y
        v_ex = ufl.as_vector([1.5 * (1 - y**2), 0 * y])
        tau_ex = ufl.as_matrix([[2 * lam * eta_p * du**2, eta_p * du], [eta_p * du, 0 * y]])
        out[Wi] = (
            _norm(v - v_ex, msh) / _norm(v_ex, msh),
            _norm(tau - tau_ex, msh) / _norm(tau_ex, msh),
            solver.monitor.last,  # least eigenvalue of c after this step, and where
        )
    return out


@pytest.fixture(scope="module")
def poiseuille_runs():
    return {ny: _poiseuille_errors(ny, [0.5, 1.0]) for ny in (40, 80)}


def test_poiseuille_exact_profile():
    u, txx, txy = poiseuille([0.0, 1.0], CHANNEL, 1.0)
    assert np.allclose(u, [1.5, 0.0])
    assert np.allclose(txy, [0.0, -3 * 0.41])
    assert np.allclose(txx, [0.0, 2 * 1.0 * 0.41 * 9])


@pytest.mark.parametrize("Wi", [0.5, 1.0])
def test_poiseuille_converges(poiseuille_runs, Wi):
    (ev1, et1, _), (ev2, et2, _) = poiseuille_runs[40][Wi], poiseuille_runs[80][Wi]
    assert max(ev1, et1, ev2, et2) < 1e-3
    rate_v, rate_tau = math.log2(ev1 / ev2), math.log2(et1 / et2)
    assert rate_v > 1.5, (ev1, ev2)
    assert rate_tau > 1.8, (et1, et2)  # P1 stress, tau_xx quadratic in y: second order


@pytest.mark.parametrize("Wi", [0.5, 1.0])
def test_poiseuille_conformation(poiseuille_runs, Wi):
    """c = [[1 + 2 s^2, s], [s, 1]] in steady shear, s = lambda gdot: least eigenvalue
    1 + s^2 - s sqrt(1 + s^2), least at the walls y = +-1 (gdot = 3 U / H there).

    Measured, relative, 40 -> 80 cells across: 2.8e-4 -> 6.9e-5 (Wi 0.5), 3.8e-4 -> 9.7e-5
    (Wi 1), below the exact value: second order, as the stress.
    """
    s = CHANNEL.relaxation_time(Wi) * 3.0
    exact = 1 + s * s - s * math.sqrt(1 + s * s)
    errors = []
    for ny in (40, 80):
        value, (x, y) = poiseuille_runs[ny][Wi][2]
        errors.append(abs(value / exact - 1))
        assert abs(abs(y) - 1) < 1e-12 and -1e-12 <= x <= 1 + 1e-12, (x, y)
    assert errors[1] < 2e-4 and math.log2(errors[0] / errors[1]) > 1.8, errors


@pytest.fixture(scope="module")
def coarse_cylinder():
    msh, facets = confined_cylinder_mesh(MPI.COMM_WORLD, H_COARSE)
    solver = SteadyOldroydB(msh, facets, CYLINDER_FLUID)
    solver.continuation([0.0])
    return msh, facets, solver


def test_newtonian_drag_factor(coarse_cylinder):
    _, _, solver = coarse_cylinder
    K, K_integral = solver.drag_coefficient(half=True)
    assert abs(K / 132.36 - 1) < 0.01, K
    assert abs(K_integral / 132.36 - 1) < 0.01, K_integral


def test_no_options_left(coarse_cylinder):
    assert not [k for k in PETSc.Options().getAll() if k.startswith("fsi_dlm_oldroydb_")]


def _stokes(msh, facets, fluid: OldroydB) -> tuple[fem.Function, fem.Function]:
    """Taylor-Hood Stokes flow of viscosity eta with the solver's boundary conditions."""
    cell = msh.basix_cell()
    W = fem.functionspace(
        msh,
        basix.ufl.mixed_element(
            [
                basix.ufl.element("Lagrange", cell, 2, shape=(2,)),
                basix.ufl.element("Lagrange", cell, 1),
            ]
        ),
    )
    (v, p), (w, q) = ufl.TrialFunctions(W), ufl.TestFunctions(W)
    ds = ufl.Measure("ds", domain=msh, subdomain_data=facets)
    n = ufl.FacetNormal(msh)
    D = ufl.sym(ufl.grad(v))
    dx = ufl.dx(metadata={"quadrature_degree": 4})  # the solver's (the cells are curved)
    a = (2 * fluid.eta * ufl.inner(D, ufl.grad(w)) - p * ufl.div(w) - q * ufl.div(v)) * dx
    a -= 2 * fluid.eta_p * ufl.inner(ufl.dot(D, n), w) * ds(OUTLET)  # n.(-pI + 2 eta_s D)n = 0
    L = ufl.inner(fem.Constant(msh, np.zeros(2)), w) * ufl.dx
    fdim = msh.topology.dim - 1
    V, _ = W.sub(0).collapse()
    Vy, _ = W.sub(0).sub(1).collapse()
    inflow, zero, zero_y = fem.Function(V), fem.Function(V), fem.Function(Vy)
    inflow.interpolate(lambda x: np.vstack([poiseuille(x[1], fluid, 0.0)[0], 0 * x[0]]))
    bcs = []
    for sub, space, value, tags in (
        (W.sub(0), V, inflow, [INLET]),
        (W.sub(0), V, zero, [WALL, CYLINDER]),
        (W.sub(0).sub(1), Vy, zero_y, [SYMMETRY, OUTLET]),
    ):
        dofs = fem.locate_dofs_topological(
            (sub, space), fdim, np.concatenate([facets.find(t) for t in tags])
        )
        bcs.append(fem.dirichletbc(value, dofs, sub))
    problem = dolfinx.fem.petsc.LinearProblem(
        a,
        L,
        bcs=bcs,
        petsc_options_prefix="test_viscoelastic_stokes_",
        petsc_options={
            "ksp_type": "preonly",
            "pc_type": "lu",
            "pc_factor_mat_solver_type": "mumps",
        },
    )
    u = problem.solve()
    return u.sub(0).collapse(), u.sub(1).collapse()


def test_wi0_is_stokes(coarse_cylinder):
    msh, facets, solver = coarse_cylinder
    v, p, tau, G = solver.fields()
    v_s, p_s = _stokes(msh, facets, CYLINDER_FLUID)
    assert _norm(v - v_s, msh) < 1e-12 * _norm(v_s, msh)
    assert _norm(p - p_s, msh) < 1e-12 * _norm(p_s, msh)
    # tau is eta_p (G + G^T), G the L2 projection of grad v
    assert _norm(tau - 0.41 * (G + G.T), msh) < 1e-12 * _norm(tau, msh)


def _cylinder_state(comm: MPI.Comm) -> list[float]:
    msh, facets = confined_cylinder_mesh(comm, H_COARSE)
    solver = SteadyOldroydB(msh, facets, CYLINDER_FLUID)
    solver.continuation([0.0, 0.3])
    v, p, tau, _ = solver.fields()
    return [*solver.drag_coefficient(half=True), _norm(v, msh), _norm(p, msh), _norm(tau, msh)]


def test_serial_equals_parallel():
    world = _cylinder_state(MPI.COMM_WORLD)
    serial = _cylinder_state(MPI.COMM_SELF)
    assert np.allclose(world, serial, rtol=1e-8, atol=0), (world, serial)
    assert 120.0 < world[0] < 128.0  # K(Wi = 0.3) below the Newtonian 132.36


def test_continuation_gives_up_and_restores(monkeypatch):
    from fsi_dlm.reference import viscoelastic

    msh, facets = channel_mesh(MPI.COMM_WORLD, 1.0, 1.0, 2, 8)
    solver = SteadyOldroydB(msh, facets, CHANNEL)
    solver.continuation([0.0])
    state = solver.u.x.array.copy()
    monkeypatch.setitem(viscoelastic.NEWTON_OPTIONS, "snes_max_it", 1)  # no Wi > 0 converges
    with pytest.raises(RuntimeError, match="Newton failed"):
        solver.continuation([0.5], min_step=0.2)  # tries 0.5, 0.25, then gives up
    assert solver.Wi == 0.0
    assert np.array_equal(solver.u.x.array, state)
    assert solver.iterations == [(0.0, 1)]
