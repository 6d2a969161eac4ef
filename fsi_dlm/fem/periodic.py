# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Periodic (and sliding, Lees-Edwards) constraints as a prolongation ``P``.

A :class:`PeriodicMap` on a (blocked) Lagrange space ``V`` of a rectangle
mesh splits its dofs into *masters* (the free unknowns) and *slaves* (the dofs
on the ``hi`` side of a :class:`~fsi_dlm.fem.pairing.Pairing`), and optionally *fixed* dofs (a
homogeneous Dirichlet condition, no unknown). Every field that satisfies the
constraints is ``x = P x_r + g``: ``P`` (global AIJ, rows = all dofs of ``V``,
columns = the masters) holds a one on each master row and the interpolation
weights on each slave row, ``g`` is the affine offset of the jumps. The
constrained problem ``A x = b`` becomes ``P^T A P x_r = P^T (b - A g)``.

A slave at the point ``p`` on the side ``x_j = hi`` pairs with the point
``p - (hi - lo) e_j - shift e_t`` (``t`` the tangential axis), wrapped back
into the box by the other pairings (``x - s mod L`` of a sliding pairing). That
point need not be a dof: its value is the trace of ``V`` on the master facet
that contains it, i.e. the 1D Lagrange interpolant through the facet's nodes
(exact: the facets of a rectangle mesh are straight and affinely
parametrised, so the trace of the cell's basis on a facet is the 1D Lagrange
basis of its nodes). Weights that land on a node that is itself a slave (the
right end of a bottom facet, on ``x = x1``) are resolved recursively, which
also sends every corner of a bi-periodic cell to the master corner.

Parallel: the master facets (boundary only: their node coordinates, global
reduced indices) are gathered to every rank; each rank builds the triplets of
its owned rows with global indices (:func:`fsi_dlm.fem.assembly.coo_matrix`).
Two-dimensional meshes only.

Sliding pairs (a tangential shift that changes with time), their mortar
pairing and its accuracy against the nodal one: :mod:`fsi_dlm.fem.sliding`.
The declaration of a pair is :class:`fsi_dlm.fem.pairing.Pairing`; the
operations with ``P`` (reduced blocks and loads, expansion) are those of
:class:`fsi_dlm.fem.prolongation.Prolongation`.
"""

from collections.abc import Sequence

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import fem, la, mesh
from fsi_dlm.fem import assembly
from fsi_dlm.fem.pairing import WEIGHT_TOL, Pairing, lagrange_basis
from fsi_dlm.fem.prolongation import Prolongation
from fsi_dlm.fem.sliding import MortarPairing

__all__ = ["PeriodicMap"]


class PeriodicMap(MortarPairing, Prolongation):
    """The prolongation ``P`` and offset ``g`` of periodic constraints on ``V``.

    Args:
        V: A (blocked) Lagrange space on a 2D mesh of a rectangle.
        pairings: The periodic pairs of sides (at most one per axis).
        fixed: Local node (block) indices, owned or ghost, whose components
            are all prescribed (no-slip walls, a moving wall, a reference
            point; from ``fem.locate_dofs_topological``): no column, zero rows
            of ``P``.
        fixed_values: The prescribed values of the fixed nodes, one per local
            dof (owned and ghost, blocked layout of ``V``: e.g. the array of a
            function holding the Dirichlet values), or None for zero. A slave
            whose paired point depends on a fixed node gets its share in
            ``g``.
        tol: Geometric tolerance (relative to the box size).

    Attributes:
        P: The prolongation (rows: layout of ``V``; columns: the masters).
        g: The offset (layout of ``V``), zero without jumps.
        g_local: The offset on the local dofs, owned and ghost.
        layout_r: ``(local, global)`` size of the reduced space.
        master_dofs: Owned blocked dofs of ``V`` of the local masters, in the
            order of the reduced numbering.
        slave_dofs: Owned blocked dofs of ``V`` on a slave node (fixed or not).

    Raises:
        ValueError: When a slave's paired point is not on a master facet.

    Note:
        Collective.
    """

    def __init__(
        self,
        V: fem.FunctionSpace,
        pairings: Sequence[Pairing],
        fixed: npt.NDArray[np.int32] | None = None,
        tol: float = 1e-10,
        fixed_values: npt.NDArray[np.float64] | None = None,
    ):
        msh = V.mesh
        if msh.geometry.dim != 2:
            raise ValueError("PeriodicMap supports 2D meshes only")
        if len({p.axis for p in pairings}) != len(pairings):
            raise ValueError("at most one pairing per axis")
        self.V, self.pairings, self.comm = V, list(pairings), msh.comm
        imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
        self.bs = bs
        nown, nloc = imap.size_local, imap.size_local + imap.num_ghosts
        self._xy = V.tabulate_dof_coordinates()[:nloc, :2]
        size = max(max(abs(p.hi - p.lo) for p in pairings), 1.0)
        self.tol = tol * size
        slave = self._on_hi(self._xy)
        is_fixed = np.zeros(nloc, dtype=bool)
        if fixed is not None:
            is_fixed[np.asarray(fixed, dtype=np.int64)] = True
        self._values = np.zeros((nloc, bs))
        if fixed_values is not None:
            vals = np.asarray(fixed_values, dtype=float)[: nloc * bs].reshape(nloc, bs)
            self._values[is_fixed] = vals[is_fixed]
        # reduced numbering of the owned free masters, scattered to the ghosts
        free = ~slave[:nown] & ~is_fixed[:nown]
        self.master_dofs = (bs * np.flatnonzero(free)[:, None] + np.arange(bs)).ravel()
        n_r = self.master_dofs.size
        start = self.comm.exscan(n_r) or 0
        self.layout_r = (n_r, self.comm.allreduce(n_r, op=MPI.SUM))
        red = la.vector(imap, bs, dtype=np.int64)
        red.array[:] = -1
        red.array[self.master_dofs] = start + np.arange(n_r, dtype=np.int64)
        red.scatter_forward()
        self._red = red.array.reshape(-1, bs).copy()
        self._segments = {p.axis: self._gather_side(msh, p, p.lo) for p in self.pairings}
        self._mortar = {p.axis: self._mortar_weights(msh, p) for p in self.pairings if p.mortar}
        self.slave_dofs = (bs * np.flatnonzero(slave[:nown])[:, None] + np.arange(bs)).ravel()
        self._build(slave, is_fixed)

    # --- geometry -------------------------------------------------------------------------

    def _on_hi(self, xy: npt.NDArray) -> npt.NDArray[np.bool_]:
        """Points on the slave side of some pairing."""
        out = np.zeros(xy.shape[0], dtype=bool)
        for p in self.pairings:
            out |= np.abs(xy[:, p.axis] - p.hi) < self.tol
        return out

    def _wrap(self, point: npt.NDArray) -> tuple[npt.NDArray, npt.NDArray]:
        """The point paired with ``point`` inside ``[lo, hi)`` of every pairing, and the jump."""
        q, off = point.astype(float).copy(), np.zeros(self.bs)
        for _ in range(8):
            changed = False
            for p in self.pairings:
                j, t, L = p.axis, 1 - p.axis, p.hi - p.lo
                jump = np.zeros(self.bs) if p.jump is None else np.asarray(p.jump, dtype=float)
                if q[j] > p.hi - self.tol:
                    q[j] -= L
                    q[t] -= p.shift
                    off += jump
                    changed = True
                elif q[j] < p.lo - self.tol:
                    q[j] += L
                    q[t] += p.shift
                    off -= jump
                    changed = True
            if not changed:
                return q, off
        raise ValueError(f"point {point} does not wrap into the periodic box")

    def _gather_side(self, msh: mesh.Mesh, p: Pairing, coord: float) -> tuple:
        """The boundary facets on the side ``x_axis = coord`` of a pairing, gathered to all ranks.

        Returns:
            ``(tmin, t, xy, red, val)``, sorted by ``tmin``: the facets'
            smallest tangential coordinate ``(nseg,)``, their nodes'
            tangential coordinates ``(nseg, m)``, coordinates ``(nseg, m, 2)``,
            reduced indices ``(nseg, m, bs)`` (-1: slave or fixed) and fixed
            values ``(nseg, m, bs)`` (zero unless fixed).
        """
        tdim = msh.topology.dim
        msh.topology.create_connectivity(tdim - 1, tdim)
        f2c = msh.topology.connectivity(tdim - 1, tdim)
        j, t = p.axis, 1 - p.axis
        facets = mesh.locate_entities_boundary(
            msh, tdim - 1, lambda x: np.abs(x[j] - coord) < self.tol
        )
        ts, xys, reds, vals = [], [], [], []
        for f in facets:
            cell = f2c.links(f)[0]
            nodes = self.V.dofmap.cell_dofs(cell)
            nodes = nodes[np.abs(self._xy[nodes, j] - coord) < self.tol]
            ts.append(self._xy[nodes, t])
            xys.append(self._xy[nodes])
            reds.append(self._red[nodes])
            vals.append(self._values[nodes])
        m = self.comm.allreduce(max((n.size for n in ts), default=0), op=MPI.MAX)
        local = (
            np.asarray(ts, dtype=float).reshape(-1, m),
            np.asarray(xys, dtype=float).reshape(-1, m, 2),
            np.asarray(reds, dtype=np.int64).reshape(-1, m, self.bs),
            np.asarray(vals, dtype=float).reshape(-1, m, self.bs),
        )
        parts = self.comm.allgather(local)
        tt = np.concatenate([q[0] for q in parts])
        order = np.argsort(tt.min(axis=1), kind="stable")
        xy = np.concatenate([q[1] for q in parts])[order]
        rd = np.concatenate([q[2] for q in parts])[order]
        vl = np.concatenate([q[3] for q in parts])[order]
        tt = tt[order]
        return tt.min(axis=1), tt, xy, rd, vl

    def _facet_weights(self, q: npt.NDArray) -> tuple:
        """The trace weights at ``q`` (on a master side): weights, coordinates, indices, values."""
        for p in self.pairings:
            if abs(q[p.axis] - p.lo) >= self.tol:
                continue
            tmin, tt, xy, rd, vl = self._segments[p.axis]
            tq = q[1 - p.axis]
            k = np.searchsorted(tmin, tq + self.tol, side="right") - 1
            if k >= 0 and tt[k].max() >= tq - self.tol:  # the facet with tmin <= tq <= tmax
                return lagrange_basis(tt[k], np.array([tq]))[0], xy[k], rd[k], vl[k]
        raise ValueError(f"the paired point {q} lies on no master facet")

    def _resolve(self, point: npt.NDArray, depth: int = 0) -> tuple[list, npt.NDArray]:
        """A slave point as a combination of masters: ``[(red (bs,), w)]`` and the offset."""
        if depth > 4:
            raise ValueError(f"periodic pairing of {point} does not resolve")
        mortar = self._mortar_terms(point)
        if mortar is not None:
            return mortar
        q, off = self._wrap(point)
        w, xy, rd, vl = self._facet_weights(q)
        terms = []
        for wi, xi, ri, vi in zip(w, xy, rd, vl, strict=True):
            if abs(wi) < WEIGHT_TOL:
                continue
            if self._on_hi(xi[None, :])[0]:
                sub, sub_off = self._resolve(xi, depth + 1)
                terms += [(r, wi * ws) for r, ws in sub]
                off = off + wi * sub_off
            else:
                terms.append((ri, wi))
                off = off + wi * vi  # a fixed master's prescribed value (zero otherwise)
        return terms, off

    # --- the matrix -----------------------------------------------------------------------

    def _build(self, slave: npt.NDArray[np.bool_], fixed: npt.NDArray[np.bool_]) -> None:
        """The rows of ``P`` on every local node (owned and ghost) and the offset ``g``.

        The owned rows form :attr:`P`; all local rows are kept (CSR, by local
        blocked dof) for :meth:`prolong_coo`, which maps coupling triplets
        whose fluid indices may be ghosts.
        """
        V, bs = self.V, self.bs
        imap = V.dofmap.index_map
        nown = imap.size_local
        nloc = nown + imap.num_ghosts
        rows, cols, vals = [], [], []  # local blocked row, global reduced column, weight
        master_nodes = np.flatnonzero(~slave & ~fixed)
        for c in range(bs):
            rows.append(bs * master_nodes + c)
            cols.append(self._red[master_nodes, c])
            vals.append(np.ones(master_nodes.size))
        offset = np.zeros((nloc, bs))
        comps = np.arange(bs)
        for i in np.flatnonzero(slave & ~fixed):
            terms, off = self._resolve(self._xy[i])
            offset[i] = off
            if not terms:
                continue
            red = np.array([r for r, _ in terms], dtype=np.int64).reshape(-1, bs)
            w = np.broadcast_to(np.array([w for _, w in terms])[:, None], red.shape)
            ok = red >= 0  # a fixed master: its value is in the offset, no column
            rows.append(np.broadcast_to(bs * i + comps, red.shape)[ok])
            cols.append(red[ok])
            vals.append(w[ok])
        lr, lc, lv = (np.concatenate(a) if a else np.zeros(0) for a in (rows, cols, vals))
        lr, lc = lr.astype(np.int64), lc.astype(np.int64)
        order = np.argsort(lr, kind="stable")
        lr, lc, lv = lr[order], lc[order], lv[order]
        self._csr = (np.searchsorted(lr, np.arange(nloc * bs + 1)), lc, lv)
        self.g_local = offset.ravel()
        own = lr < nown * bs
        gnodes = imap.local_to_global(np.arange(nown, dtype=np.int32)).astype(np.int64)
        grow = bs * gnodes[lr[own] // bs] + lr[own] % bs
        coo = (grow, lc[own], lv[own])
        #: the owned triplets of ``P`` (global rows, reduced columns, weights)
        self.coo = coo
        self.P = assembly.coo_matrix(self.comm, coo, assembly.layout(V), self.layout_r)
        self.g = self.P.createVecLeft()
        self.g.setArray(offset[:nown].ravel())
        self.has_offset = bool(self.comm.allreduce(np.abs(offset).max(initial=0.0), op=MPI.MAX))
        # global blocked index -> local blocked index, for prolong_coo
        glob = (
            bs * imap.local_to_global(np.arange(nloc, dtype=np.int32)).astype(np.int64)[:, None]
            + np.arange(bs)
        ).ravel()
        self._glob_order = np.argsort(glob)
        self._glob_sorted = glob[self._glob_order]
