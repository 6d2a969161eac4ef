# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A prolongation ``x = P x_r + g`` and what the engine does with it.

:class:`Prolongation` holds the operations on a constrained space whose
fields are ``x = P x_r + g`` (``P``: rows on all dofs of ``V``, columns on
the reduced unknowns ``x_r``; ``g``: an affine offset): the reduced blocks
``P^T A P`` and ``P_row^T A P_col``, the reduced loads ``P^T (b - A g)``, the
expansion of a reduced solution, and coupling triplets mapped through the
rows of ``P``. :class:`fsi_dlm.fem.periodic.PeriodicMap` builds ``P`` and
``g`` of periodic constraints.
"""

from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

from dolfinx import fem
from fsi_dlm.fem import assembly

__all__ = ["Prolongation"]


class Prolongation:
    """Reductions and expansions through a prolongation ``P`` and offset ``g``.

    The base of :class:`fsi_dlm.fem.periodic.PeriodicMap`, which sets the
    attributes used here: ``V``, ``comm``, ``P``, ``g``, ``has_offset``,
    ``coo`` (the owned triplets of ``P``), ``layout_r``, ``master_dofs`` and,
    for :meth:`prolong_coo`, the local rows of ``P`` (``_csr``) and the local
    dofs' sorted global indices (``_glob_sorted``, ``_glob_order``).
    """

    def prolong_coo(
        self, index: npt.NDArray[np.int64], vals: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Triplet indices on ``V`` mapped to the reduced space through the local rows of ``P``.

        For triplets ``(i, j, a)`` of a block with rows (or columns) on ``V``,
        the block times ``P`` (columns) or ``P^T`` times it (rows) has the
        triplets ``(r, j, a P_ir)`` for the nonzeros ``P_ir`` of row ``i``.

        Args:
            index: Global blocked dofs of ``V`` (of local nodes, owned or
                ghost); negative ones (fixed dofs) are dropped.
            vals: The triplets' values.

        Returns:
            ``(source, reduced, values)``: the triplet each new one comes
            from, its reduced index, its value.
        """
        index = np.asarray(index, dtype=np.int64)
        gs = self._glob_sorted
        pos = np.clip(np.searchsorted(gs, index), 0, max(gs.size - 1, 0))
        ok = (index >= 0) & (gs[pos] == index)
        if not np.all(ok | (index < 0)):
            raise ValueError("prolong_coo: an index is no local dof of V")
        local = np.where(ok, self._glob_order[pos], 0)
        indptr, cols, w = self._csr
        start, count = indptr[local], np.where(ok, indptr[local + 1] - indptr[local], 0)
        source = np.repeat(np.arange(index.size), count)
        first = np.repeat(start - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
        k = first + np.arange(source.size)
        return source, cols[k], np.asarray(vals, dtype=float)[source] * w[k]

    # --- reduction and expansion ----------------------------------------------------------
    def reduce(self, A: PETSc.Mat) -> PETSc.Mat:
        """``P^T A P`` of a square block on ``V`` (PETSc ``PtAP``)."""
        return A.PtAP(self.P)

    def split(self, rows: npt.NDArray[np.bool_]) -> tuple[PETSc.Mat, PETSc.Mat]:
        """``P = Q + S``: ``S`` the rows of ``P`` where ``rows`` (owned blocked dofs) holds.

        For a sliding pair whose slave rows change with the shift while the
        others stay: see :class:`fsi_dlm.fem.sliding.SplitReduction`.
        """
        grow, col, val = self.coo
        lo = self.P.getOwnershipRange()[0]
        mine = np.asarray(rows, dtype=bool)[grow - lo]
        lv, lr = assembly.layout(self.V), self.layout_r
        Q = assembly.coo_matrix(self.comm, (grow[~mine], col[~mine], val[~mine]), lv, lr)
        S = assembly.coo_matrix(self.comm, (grow[mine], col[mine], val[mine]), lv, lr)
        return Q, S

    @staticmethod
    def reduce_rect(
        A: PETSc.Mat, P_row: "Prolongation | None", P_col: "Prolongation | None"
    ) -> PETSc.Mat:
        """``P_row^T A P_col`` of an off-diagonal block (None: no constraint on that side).

        E.g. ``reduce_rect(G_f, Pv, None)`` for the velocity-pressure block of
        a discontinuous pressure (no constraint on the pressure).
        """
        AP = A if P_col is None else A.matMult(P_col.P)
        if P_row is None:
            return AP if P_col is not None else A.copy()
        return P_row.P.transposeMatMult(AP)

    def restrict(self, b: PETSc.Vec) -> PETSc.Vec:
        """``P^T b`` (a load on ``V`` to the reduced space)."""
        br = self.P.createVecRight()
        self.P.multTranspose(b, br)
        return br

    def lift(self, A: PETSc.Mat, b: PETSc.Vec | None = None) -> PETSc.Vec:
        """``b - A g``: the offset lifted from a block whose columns are on ``V``.

        For the rows that are not reduced (e.g. the continuity rows ``G^T``);
        ``b`` None is zero.
        """
        r = A.createVecLeft()
        if b is None:
            r.set(0.0)
        else:
            b.copy(r)
        if self.has_offset:
            Ag = A.createVecLeft()
            A.mult(self.g, Ag)
            r.axpy(-1.0, Ag)
        return r

    def reduce_rhs(self, A: PETSc.Mat, b: PETSc.Vec) -> PETSc.Vec:
        """``P^T (b - A g)``: the reduced load of the square block ``A`` with the jumps lifted."""
        return self.restrict(self.lift(A, b))

    def expand(self, x_r: PETSc.Vec, out: fem.Function | None = None) -> PETSc.Vec:
        """``x = P x_r + g``; written (with the ghosts) into ``out`` when given."""
        x = self.P.createVecLeft()
        self.P.mult(x_r, x)
        x.axpy(1.0, self.g)
        if out is not None:
            n = x.getLocalSize()
            out.x.array[:n] = x.getArray(readonly=True)
            out.x.scatter_forward()
        return x

    def master_values(self, u: fem.Function) -> PETSc.Vec:
        """The reduced vector of the master values of ``u`` (injection)."""
        x_r = self.P.createVecRight()
        x_r.setArray(u.x.array[self.master_dofs])
        return x_r
