# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Sliding (Lees-Edwards) pairs: the mortar pairing, and the reduction of a moving pair.

A sliding pair of sides (:class:`fsi_dlm.fem.pairing.Pairing` with a
``shift`` that changes with time) pairs each slave with a shifted master
point. :class:`MortarPairing` (a part of
:class:`fsi_dlm.fem.periodic.PeriodicMap`) makes the slave trace the L2
projection of the shifted master trace (``mortar=True``) instead of its
nodal interpolant; :class:`SplitReduction` re-forms ``P^T K P`` cheaply
while only the sliding pair's rows of ``P`` change.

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
    projection's error (measured, :func:`fsi_dlm.fem.pairing.trace_jump` of a stiff disk crossing
    the sliding top of ``shear-frame``, docs/frames.md: 6.7e-16 against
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

from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

from dolfinx import mesh
from fsi_dlm.fem.pairing import WEIGHT_TOL, Pairing, lagrange_basis
from fsi_dlm.fem.prolongation import Prolongation

__all__ = ["MortarPairing", "SplitReduction"]

#: Inverses of slave-side mass matrices of mortar pairings, by the side's mesh: a sliding
#: pair is rebuilt at every step with the same side (a dense solve cost 0.3 s at 256 nodes).
_MASS_INVERSES: dict[tuple[bytes, bytes], npt.NDArray[np.float64]] = {}


class MortarPairing:
    """The mortar pairing's weights: the part of :class:`fsi_dlm.fem.periodic.PeriodicMap` for them.

    Uses the map's pairings, tolerance ``tol``, block size ``bs``, the
    gathered master sides (``_segments``; ``_gather_side``)
    and keeps the weights of each mortar pairing in ``_mortar``.
    """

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
            phi = lagrange_basis(tt_s[a], xq)  # (nq, m)
            M[np.ix_(idx_s[a], idx_s[a])] += phi.T @ (wq[:, None] * phi)
            for shift in (s - L, s, s + L):
                lo_, hi_ = tt_m.min(axis=1) + shift, tt_m.max(axis=1) + shift
                cand = np.flatnonzero((np.minimum(hi_, sb) - np.maximum(lo_, sa)) > self.tol)
                for b in cand:
                    c0, c1 = max(lo_[b], sa), min(hi_[b], sb)
                    xo = 0.5 * (c1 - c0) * gx + 0.5 * (c1 + c0)
                    wo = 0.5 * (c1 - c0) * gw
                    phi_o = lagrange_basis(tt_s[a], xo)
                    psi_o = lagrange_basis(tt_m[b], xo - shift)
                    B[np.ix_(idx_s[a], idx_m[b])] += phi_o.T @ (wo[:, None] * psi_o)
        key = (tt_s.tobytes(), ts.tobytes())  # the slave side's mesh: M^-1 kept across shifts
        if key not in _MASS_INVERSES:
            if len(_MASS_INVERSES) >= 8:
                _MASS_INVERSES.pop(next(iter(_MASS_INVERSES)))
            _MASS_INVERSES[key] = np.linalg.inv(M)
        W = _MASS_INVERSES[key] @ B
        W[np.abs(W) < WEIGHT_TOL * np.abs(W).max(initial=1.0)] = 0.0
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

    def reduce(self, pmap: Prolongation) -> PETSc.Mat:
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
