# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Periodic (and sliding, Lees-Edwards) constraints as a prolongation ``P``.

A :class:`PeriodicMap` on a (blocked) Lagrange space ``V`` of a rectangle
mesh splits its dofs into *masters* (the free unknowns) and *slaves* (the dofs
on the ``hi`` side of a :class:`Pairing`), and optionally *fixed* dofs (a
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

Note:
    The nodal (collocation) pairing is conforming only when the shift is a
    multiple of the cell size: then each top facet maps onto one bottom facet
    and ``P`` spans exactly the shift-periodic Q2 space (Stokes converges at
    the Q2 rate). For any other shift the top trace is the P2 interpolant of
    the shifted, piecewise-P2 bottom trace, which differs from it inside a
    facet: the space is not ``H^1`` on the sheared torus, the flux through the
    sliding pair is not conserved (``P^T G 1 != 0``: no constant pressure
    mode) and a Stokes solve converges only slowly (measured: velocity L2
    2.5e-3, 1.9e-3, 6.2e-4 on 8, 16, 32 cells; pressure error ~3e-2, not
    decreasing); even the linear shear is not reproduced (max error 2.9e-3 at
    shift 0.3 on 8 x 8 cells: the top traction's share, the integral of the
    interpolated test function, differs from the bottom's). What it does
    give: the two traces agree exactly at every slave node (``P x + g``
    holds to round-off), where the mortar pairing's differ by the
    projection's error (measured, :func:`trace_jump` of a stiff disk crossing
    the sliding top of ``shear-frame``, docs/suspensions.md: 6.7e-16 against
    1.2e-3 at the nodes, 2.6e-3 against 1.5e-3 between them, 64 x 64 cells).

    A ``mortar`` pairing makes the top trace the L2 projection of the shifted
    bottom trace onto the top trace space instead (a mortar method whose
    multiplier space is the whole periodic top trace space: no crosspoints).
    The projection keeps the integral of every trace (constants lie in the
    space), so the flux is conserved and ``P^T G 1 = 0`` (the pressure has
    its constant mode, as for a plain periodic cell), the linear shear
    ``(gamma y, 0)`` is reproduced at every shift, and Stokes converges at
    the Q2 rate (measured in tests/fem/test_periodic.py: L2 7.06e-5, 8.89e-6,
    1.11e-6 on 8, 16, 32 cells at shifts 0.3 and 0.77, rate 3.0; linear shear
    exact to 2e-14). The weights ``M^-1 B`` fill a slave row with every master
    of the side (the inverse of the 1D mass matrix decays but is dense; the
    entries below 1e-14 of the largest are dropped); at a conforming shift
    they reduce to the nodal ones.
"""

import dataclasses
from collections.abc import Sequence

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

from dolfinx import fem, la, mesh
from fsi_dlm.fem import assembly

__all__ = ["Pairing", "PeriodicMap", "SplitReduction", "trace_jump"]

_WEIGHT_TOL = 1e-14  # weights below this (relative) are exact zeros of the trace basis

#: Inverses of slave-side mass matrices of mortar pairings, by the side's mesh: a sliding
#: pair is rebuilt at every step with the same side (a dense solve cost 0.3 s at 256 nodes).
_MASS_INVERSES: dict[tuple[bytes, bytes], npt.NDArray[np.float64]] = {}


@dataclasses.dataclass(frozen=True)
class Pairing:
    """A pair of opposite sides ``x_axis = lo`` (masters) and ``x_axis = hi`` (slaves).

    Attributes:
        axis: The normal axis of the two sides (0: left/right, 1: bottom/top).
        lo, hi: Their coordinates (the translation is ``(hi - lo) e_axis``).
        shift: Tangential shift ``s``: the slave at tangential coordinate ``t``
            pairs with the master point at ``t - s`` (wrapped by the other
            pairing). Zero for plain periodicity.
        jump: Value added on the slaves, one number per component of ``V``
            (e.g. ``(gamma * H, 0)``: top velocity = bottom velocity + jump), or
            None.
        mortar: The slave trace is the L2 projection (onto the slave side's
            trace space) of the shifted master trace, instead of its nodal
            interpolant: conforming in the weak (mortar) sense at every shift
            (see the module note); the same as the nodal pairing when the
            shift is a multiple of the cell size. Needs the other axis paired
            (the tangential period).
    """

    axis: int
    lo: float
    hi: float
    shift: float = 0.0
    jump: Sequence[float] | None = None
    mortar: bool = False


class PeriodicMap:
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
                return _lagrange(tt[k], np.array([tq]))[0], xy[k], rd[k], vl[k]
        raise ValueError(f"the paired point {q} lies on no master facet")

    def _period(self, p: Pairing) -> tuple[float, float]:
        """The tangential interval ``[t0, t1)`` of a pairing's sides (from the other pairing)."""
        for o in self.pairings:
            if o.axis != p.axis:
                return o.lo, o.hi
        raise ValueError("a mortar pairing needs the tangential axis paired too")

    def _mortar_weights(self, msh: mesh.Mesh, p: Pairing) -> tuple:
        """The L2 projection of the shifted master trace onto the slave side's trace space.

        Both traces are periodic in the tangential coordinate (period ``L``
        from the other pairing): the slave trace space has one node per
        distinct tangential coordinate in ``[t0, t1)``. With the slave
        side's mass matrix ``M_ik = int phi_i phi_k`` and ``B_ik = int phi_i
        psi_k(t - s)`` (``psi_k`` the master trace basis), the slave values
        are ``W u_master``, ``W = M^-1 B``, both integrated exactly (Gauss,
        4 points, on the overlaps of slave facets and shifted master facets).

        Returns:
            ``(t_slave, W, red, val)``: the slave nodes' tangential
            coordinates (sorted), ``W`` ``(n_slave, n_master)``, the masters'
            reduced indices and fixed values ``(n_master, bs)``.
        """
        t0, t1 = self._period(p)
        L = t1 - t0
        _, tt_s, _, _, _ = self._gather_side(msh, p, p.hi)
        _, tt_m, _, rd_m, vl_m = self._segments[p.axis]

        def nodes(tt):
            tk = np.mod(tt - t0, L) + t0
            tk[np.abs(tk - t1) < self.tol] = t0
            uniq = np.unique(np.round(tk.ravel() / self.tol).astype(np.int64))
            coords = uniq * self.tol
            index = np.searchsorted(uniq, np.round(tk / self.tol).astype(np.int64))
            return coords, index

        ts, idx_s = nodes(tt_s)
        tm, idx_m = nodes(tt_m)
        if not (ts.size and tm.size):
            raise ValueError("a mortar pairing needs both sides on the mesh")
        # the masters' reduced indices / fixed values, by master trace node
        red = np.full((tm.size, self.bs), -1, dtype=np.int64)
        val = np.zeros((tm.size, self.bs))
        here = np.abs(tt_m.ravel() - t1) >= self.tol  # the end t1 is the node at t0
        red[idx_m.ravel()[here]] = rd_m.reshape(-1, self.bs)[here]
        val[idx_m.ravel()[here]] = vl_m.reshape(-1, self.bs)[here]
        gx, gw = np.polynomial.legendre.leggauss(4)
        M = np.zeros((ts.size, ts.size))
        B = np.zeros((ts.size, tm.size))
        s = np.mod(p.shift, L)
        for a in range(tt_s.shape[0]):
            sa, sb = tt_s[a].min(), tt_s[a].max()
            xq = 0.5 * (sb - sa) * gx + 0.5 * (sb + sa)
            wq = 0.5 * (sb - sa) * gw
            phi = _lagrange(tt_s[a], xq)  # (nq, m)
            M[np.ix_(idx_s[a], idx_s[a])] += phi.T @ (wq[:, None] * phi)
            for shift in (s - L, s, s + L):
                lo_, hi_ = tt_m.min(axis=1) + shift, tt_m.max(axis=1) + shift
                cand = np.flatnonzero((np.minimum(hi_, sb) - np.maximum(lo_, sa)) > self.tol)
                for b in cand:
                    c0, c1 = max(lo_[b], sa), min(hi_[b], sb)
                    xo = 0.5 * (c1 - c0) * gx + 0.5 * (c1 + c0)
                    wo = 0.5 * (c1 - c0) * gw
                    phi_o = _lagrange(tt_s[a], xo)
                    psi_o = _lagrange(tt_m[b], xo - shift)
                    B[np.ix_(idx_s[a], idx_m[b])] += phi_o.T @ (wo[:, None] * psi_o)
        key = (tt_s.tobytes(), ts.tobytes())  # the slave side's mesh: M^-1 kept across shifts
        if key not in _MASS_INVERSES:
            if len(_MASS_INVERSES) >= 8:
                _MASS_INVERSES.pop(next(iter(_MASS_INVERSES)))
            _MASS_INVERSES[key] = np.linalg.inv(M)
        W = _MASS_INVERSES[key] @ B
        W[np.abs(W) < _WEIGHT_TOL * np.abs(W).max(initial=1.0)] = 0.0
        return ts, W, red, val

    def _mortar_terms(self, point: npt.NDArray) -> tuple[list, npt.NDArray] | None:
        """A slave on the slave side of a mortar pairing: ``[(red, w)]`` and the offset."""
        for p in self.pairings:
            if not p.mortar or abs(point[p.axis] - p.hi) >= self.tol:
                continue
            ts, W, red, val = self._mortar[p.axis]
            t0, t1 = self._period(p)
            tq = np.mod(point[1 - p.axis] - t0, t1 - t0) + t0
            if abs(tq - t1) < self.tol:
                tq = t0
            i = int(np.argmin(np.abs(ts - tq)))
            if abs(ts[i] - tq) > self.tol:
                raise ValueError(f"the slave {point} is no node of the slave trace space")
            off = np.zeros(self.bs) if p.jump is None else np.asarray(p.jump, dtype=float).copy()
            k = np.flatnonzero(W[i])
            off += W[i, k] @ val[k]
            return [(red[kk], W[i, kk]) for kk in k], off
        return None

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
            if abs(wi) < _WEIGHT_TOL:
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
        others stay: see :class:`SplitReduction`.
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
        A: PETSc.Mat, P_row: "PeriodicMap | None", P_col: "PeriodicMap | None"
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


def _lagrange(nodes: npt.NDArray, t: npt.NDArray) -> npt.NDArray:
    """The 1D Lagrange basis of ``nodes`` (m,) at the points ``t`` (n,): ``(n, m)``."""
    eye = np.eye(nodes.size, dtype=bool)
    diff = np.where(eye, 1.0, nodes[:, None] - nodes[None, :])  # (m, m)
    fac = np.where(eye[None], 1.0, t[:, None, None] - nodes[None, None, :])  # (n, m, m)
    return np.prod(fac / diff[None], axis=2)


class SplitReduction:
    """``P^T K P`` of a constant symmetric ``K`` while only some rows of ``P`` change.

    With ``P = Q + S`` (``Q`` constant, ``S`` the few changing rows: the
    slaves of a sliding pair), ``P^T K P = Q^T K Q + C + C^T + S^T K S`` with
    ``C = Q^T K S``: ``Q^T K Q`` is formed once, the rest from the thin
    ``K S`` (measured, 128 x 128 cells: 0.8-1.0 s for the whole ``PtAP``).

    Args:
        K: The constant square block (symmetric: checked).
        rows: Owned blocked dofs of the changing rows.

    Note:
        Collective.
    """

    def __init__(self, K: PETSc.Mat, rows: npt.NDArray[np.bool_]):
        self.K, self.rows = K, np.asarray(rows, dtype=bool)
        self.symmetric = bool(K.isSymmetric(1e-12 * max(K.norm(PETSc.NormType.INFINITY), 1.0)))
        self._A0: PETSc.Mat | None = None
        self._Q: PETSc.Mat | None = None

    def reduce(self, pmap: PeriodicMap) -> PETSc.Mat:
        """``P^T K P`` of ``pmap`` (whose ``Q`` part must not change between calls)."""
        if not self.symmetric:
            return pmap.reduce(self.K)
        Q, S = pmap.split(self.rows)
        if self._A0 is None:
            self._Q, self._A0 = Q, self.K.PtAP(Q)
        else:
            Q.destroy()
            Q = self._Q
        KS = self.K.matMult(S)
        C = Q.transposeMatMult(KS)
        E = S.transposeMatMult(KS)
        CT = C.transpose(PETSc.Mat())  # out of place (None: in place)
        diff = PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN
        C.axpy(1.0, CT, structure=diff)
        C.axpy(1.0, E, structure=diff)
        out = self._A0.copy()
        out.axpy(1.0, C, structure=diff)
        for M in (S, KS, C, E, CT):
            M.destroy()
        return out

    def destroy(self) -> None:
        """Free the cached ``Q`` and ``Q^T K Q``."""
        for M in (self._Q, self._A0):
            if M is not None:
                M.destroy()


def _eval_points(v: fem.Function, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``v`` at replicated points ``(n, 2)`` on every rank (each from the owned cells holding it).

    A point on the boundary between two ranks' cells is found on both: the mean of the
    (equal, to round-off) values is returned. Collective.
    """
    from dolfinx import geometry

    msh = v.function_space.mesh
    tdim = msh.topology.dim
    n = msh.topology.index_map(tdim).size_local
    tree = geometry.bb_tree(msh, tdim, entities=np.arange(n, dtype=np.int32), padding=1e-12)
    x = np.zeros((points.shape[0], 3))
    x[:, :2] = points
    cells = geometry.compute_colliding_cells(msh, geometry.compute_collisions_points(tree, x), x)
    bs = v.function_space.dofmap.index_map_bs
    total = np.zeros((points.shape[0], bs + 1))
    hit = np.flatnonzero(np.diff(cells.offsets) > 0)
    if hit.size:
        first = np.array([cells.links(i)[0] for i in hit], dtype=np.int32)
        total[hit, :bs] = v.eval(x[hit], first).reshape(hit.size, bs)
        total[hit, bs] = 1.0
    msh.comm.Allreduce(MPI.IN_PLACE, total, op=MPI.SUM)
    if np.any(total[:, bs] == 0):
        raise ValueError("trace_jump: a point lies in no cell of the mesh")
    return total[:, :bs] / total[:, bs : bs + 1]


def trace_jump(
    v: fem.Function, pairing: Pairing, period: tuple[float, float], per_edge: int = 10
) -> tuple[float, float]:
    """The largest jump of ``v`` across a pair of sides, at the slave nodes and between them.

    The jump at a point ``t`` of the slave side ``x_axis = hi`` is ``v(t) -
    v(t - s mod period on lo) - jump``: zero for a conforming pairing. Both
    values come from dolfinx's evaluation of ``v`` in the cells (not from
    ``P``): at the slave side's nodes (the distinct tangential coordinates of
    the dofs on it, vertices and edge midpoints) and at ``per_edge`` equally
    spaced points inside each of its facets (none of them a node).

    Args:
        v: A (blocked) Lagrange function on a 2D rectangle mesh.
        pairing: The pair of sides (its ``shift`` and ``jump`` as solved).
        period: The tangential interval ``[t0, t1)`` (the other pair's sides).
        per_edge: Points between the nodes on each facet.

    Returns:
        ``(at_nodes, between)``: the largest component-wise absolute jumps.

    Note:
        Collective.
    """
    V = v.function_space
    j, t = pairing.axis, 1 - pairing.axis
    t0, t1 = period
    L = t1 - t0
    tol = 1e-10 * max(L, abs(pairing.hi - pairing.lo), 1.0)
    n = V.dofmap.index_map.size_local
    xy = V.tabulate_dof_coordinates()[:n, :2]
    on = np.concatenate(V.mesh.comm.allgather(xy[np.abs(xy[:, j] - pairing.hi) < tol, t]))
    _, first = np.unique(np.round(on / tol), return_index=True)  # one of each (sorted)
    nodes = on[first]  # the dofs' own coordinates, not rounded ones
    ends = nodes[::2]  # the facets' vertices (a Q2 side: vertex, midpoint, vertex, ...)
    frac = (np.arange(per_edge) + 0.5) / per_edge
    inner = (ends[:-1, None] + frac[None, :] * np.diff(ends)[:, None]).ravel()
    jump = np.zeros(V.dofmap.index_map_bs) if pairing.jump is None else np.asarray(pairing.jump)
    out = []
    for tt in (nodes, inner):
        slave = np.zeros((tt.size, 2))
        slave[:, j], slave[:, t] = pairing.hi, tt
        master = np.zeros((tt.size, 2))
        master[:, j], master[:, t] = pairing.lo, np.mod(tt - pairing.shift - t0, L) + t0
        d = _eval_points(v, slave) - _eval_points(v, master) - jump
        out.append(float(np.abs(d).max(initial=0.0)))
    return out[0], out[1]
