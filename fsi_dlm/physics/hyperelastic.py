# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Finite strain: the incompressible neo-Hookean solid, linearised for Newton's method.

The paper's solid is linear, written on the undeformed configuration: a
particle that turns through a large angle accrues a spurious strain of the
order of the angle squared. :class:`NeoHookean` holds the total-Lagrangian
neo-Hookean solid of :func:`fsi_dlm.forms.neo_hookean_residual` for one
:class:`fsi_dlm.physics.solid.SolidBody`. Within a time step the engine solves the
whole system (fluid, solids, multipliers) by Newton's method: at each
iterate it asks for the solid's tangent blocks and right-hand side, here, and
solves the same block system with them. The fluid and multiplier rows are
linear, so their part of Newton's update is exact after one iteration.

With the unknowns of a step being the displacement increment ``du`` (the
total displacement is ``u = u_n + du``; in steady mode ``u = du``) and the
*total* solid pressure ``p``, Newton's update at the iterate ``(du_k, p_k)``
solves::

    K_t du + G_t p - N_s lambda = K_t du_k + G_t p_k - R_u(u_k, p_k)
    D_t du                      = D_t du_k - R_p(u_k)

with ``K_t, G_t, D_t`` the derivatives of the residuals ``R_u, R_p`` with
respect to ``u`` and ``p``. The tangent blocks are handed to
:class:`fsi_dlm.engine.linear_system.BlockSystem` as a coupling group (their
sparsity is fixed, their values change every iterate).
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import basix
import dolfinx.fem.petsc
import ufl
from dolfinx import fem
from fsi_dlm.fem import assembly
from fsi_dlm.fem.coupling import COO
from fsi_dlm.forms import NEO_HOOKEAN_DEGREE, neo_hookean_residual

__all__ = ["NeoHookean", "csr_coo"]


def csr_coo(A: PETSc.Mat) -> COO:
    """The owned entries of an AIJ matrix as triplets with global indices (CSR order)."""
    ai, aj, av = A.getValuesCSR()
    r0, _ = A.getOwnershipRange()
    rows = r0 + np.repeat(np.arange(ai.size - 1, dtype=np.int64), np.diff(ai))
    return rows, aj.astype(np.int64), av.copy()


class NeoHookean:
    """The neo-Hookean solid of one body: residuals, tangents, Newton right-hand sides.

    Args:
        body: The :class:`fsi_dlm.physics.solid.SolidBody` (its spaces, ``u``, ``du``,
            ``dps`` (here the total pressure), ``mu`` and ``bcs``).

    Note:
        Collective.
    """

    def __init__(self, body):
        self.body = b = body
        W, R = b.W, b.R
        self.u_k = fem.Function(W, name="displacement_iterate")  # u_n + du_k
        self.p_k = fem.Function(R, name="pressure_iterate")
        w, q = ufl.TestFunction(W), ufl.TestFunction(R)
        R_u, R_p = neo_hookean_residual(self.u_k, self.p_k, w, q, b.mu)
        du, dp = ufl.TrialFunction(W), ufl.TrialFunction(R)
        K_t = ufl.derivative(R_u, self.u_k, du)
        G_t = ufl.derivative(R_u, self.p_k, dp)
        D_t = ufl.derivative(R_p, self.u_k, du)
        self._a = [fem.form(a) for a in (K_t, G_t, D_t)]
        self._L = [
            fem.form(ufl.action(K_t, b.du) + ufl.action(G_t, self.p_k) - R_u),
            fem.form(ufl.action(D_t, b.du) - R_p),
        ]
        self._J = fem.Expression(
            ufl.det(ufl.Identity(W.mesh.geometry.dim) + ufl.grad(self.u_k)),
            _gauss_points(W.mesh),
        )
        self.K_t = self.G_t = self.D_t = None
        self.b_u = assembly.zero_vector(W)
        self.b_p = assembly.zero_vector(R)

    def start(self, steady: bool) -> None:
        """Begin a step's Newton iteration: ``du_0 = 0``, ``p_0`` the last pressure.

        Note:
            Collective.
        """
        b = self.body
        b.du.x.array[:] = 0.0 if not steady else b.u.x.array
        b.dps.x.array[:] = b.ps.x.array

    def iterate(self, steady: bool) -> None:
        """Tangent blocks and right-hand sides at the iterate ``(du, dps)`` of the body.

        Note:
            Collective.
        """
        b = self.body
        base = 0.0 if steady else b.u.x.array
        self.u_k.x.array[:] = base + b.du.x.array
        self.p_k.x.array[:] = b.dps.x.array
        bcs = b.bcs
        if self.K_t is None:
            self.K_t = assembly.assemble_block(self._a[0], bcs, 1.0)
            self.G_t = assembly.assemble_block(self._a[1], bcs)
            self.D_t = assembly.assemble_block(self._a[2], bcs)
        else:
            for A, a, diag in zip((self.K_t, self.G_t, self.D_t), self._a, (1.0, 0.0, 0.0)):
                A.zeroEntries()
                dolfinx.fem.petsc.assemble_matrix(A, a, bcs=bcs, diag=diag)
                A.assemble()
        for vec, L in zip((self.b_u, self.b_p), self._L):
            with vec.localForm() as loc:
                loc.set(0.0)
            dolfinx.fem.petsc.assemble_vector(vec, L)
            vec.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(self.b_u, bcs)

    def parts(self, ub: int, qb: int) -> list[tuple[int, int, COO]]:
        """The tangent blocks as ``(row block, column block, triplets)`` for the system."""
        return [
            (ub, ub, csr_coo(self.K_t)),
            (ub, qb, csr_coo(self.G_t)),
            (qb, ub, csr_coo(self.D_t)),
        ]

    def min_det(self) -> float:
        """The smallest ``det F`` at the Gauss points of the iterate (over all processes).

        Note:
            Collective.
        """
        msh = self.body.mesh
        n = msh.topology.index_map(msh.topology.dim).size_local
        vals = self._J.eval(msh, np.arange(n, dtype=np.int32))
        local = float(np.min(vals)) if vals.size else np.inf
        return msh.comm.allreduce(local, op=MPI.MIN)


def _gauss_points(msh) -> np.ndarray:
    """The reference Gauss points of the neo-Hookean forms' rule."""
    cell = basix.CellType.quadrilateral if msh.topology.dim == 2 else basix.CellType.hexahedron
    points, _ = basix.make_quadrature(cell, NEO_HOOKEAN_DEGREE)
    return points
