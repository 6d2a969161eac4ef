# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Physical time with a fixed fluid factorisation: the Schur complement on the solids' unknowns.

In a physical-time run (a free particle) the fluid block of the system never
changes; what changes is small: the coupling (the multiplier points move
about 0.1 fluid cell a step, so every coupling value changes) and the
solid's tangent (every Newton iterate). An earlier factorisation of the
whole system preconditions these changes badly: FGMRES needed about 7
iterations per 1e-3 of residual a step after a factorisation, about 22 a
step at F(128x64), and refactorised every second step.

Here the system is split into the fluid unknowns ``y`` (velocity, pressure,
the zero-mean multiplier) and the solids' ``s`` (displacement, pressure,
multipliers)::

    [ F     A_fs ] [y]   [b_f]
    [ A_sf  A_ss ] [s] = [b_s]

``F`` is factorised once (MUMPS). The coupling blocks touch only the fluid
dofs ``D`` of the cells that hold points, so the Schur complement
``A_ss - A_sf F^-1 A_fs = A_ss - A_sf[:, D] G A_fs[D, :]`` needs only
``G = (F^-1)_DD``. Its entries come from MUMPS' computation of entries of
the inverse (ICNTL(30), pruned solves: 1-3.5 s for 3218^2 entries at
F(128x64), against 4-7 ms a column for full solves; in parallel from process
0's own factorisation of ``F``); they are kept while the points visit the same cells,
and a point that enters a new cell adds the dofs of the cells around the
points (:data:`fsi_dlm.engine.green.HALO`). ``F`` is symmetric, so a new column
also gives the new row. The complement is small (1108 unknowns for 226 solid
nodes: dense, the same on every process) and solved exactly at each Newton iterate: the
step's first iterate factorises it (LU), the later ones take chord steps on
the exact residual with that LU while they contract by ``CHORD_RATE``
(Newton's fixed point, not an approximation of it); the fluid follows by
one solve with ``F`` at the end of the step. The step's result is the same
as with the Krylov solves to their tolerance (``tests/engine/test_schur.py``:
within 4e-11).

:class:`FluidSchur` is used where it pays (:func:`eligible`): solids
without fluid stress (``B_V``, ``D_V``), a small enough Schur complement and
a symmetric ``F``. The entries of ``F^-1`` themselves are computed by its part
:class:`fsi_dlm.engine.green.GreenColumns`.
"""

import logging
import time

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

from fsi_dlm.engine.flat import FlatLayout
from fsi_dlm.engine.green import GreenColumns, gather
from fsi_dlm.engine.green import _get_inverse_function as _get_inverse_function  # for benchmarks
from fsi_dlm.engine.solver_options import SOLVER_OPTIONS, scoped_options
from fsi_dlm.fem import assembly
from fsi_dlm.physics.hyperelastic import csr_coo

__all__ = ["MAX_GREEN", "MAX_SCHUR", "FluidSchur", "SchurSizeError", "eligible"]

logger = logging.getLogger(__name__)

#: Most solid unknowns (displacement, pressure, multipliers of all solids) for the dense Schur
#: complement (its LU at every Newton iterate: about 0.03 s at 1100 unknowns).
MAX_SCHUR = 2500
#: Most columns of ``F^-1`` kept (a dense square of their entries: 288 MB); then the cache
#: starts afresh, and if the points need more the Krylov path takes over.
MAX_GREEN = 6000
#: Newton's later iterates within a step reuse the step's LU of the Schur complement (chord
#: steps on the exact residual: the same fixed point) while each change is below this fraction
#: of the one before; else the next iterate factorises afresh.
CHORD_RATE = 0.01


class SchurSizeError(RuntimeError):
    """The Schur path cannot go on (too many columns of ``F^-1``): the Krylov path takes over."""


def eligible(solver) -> bool:
    """Whether a physical-time run of ``solver`` should use :class:`FluidSchur`."""
    if solver.params.solver == "lu":
        return False
    if getattr(solver.fluid, "periodic", None) is not None:
        return False  # periodic constraints (P, jumps, the mean-velocity shift): not known here
    if getattr(solver, "polymer", None) is not None:
        return False  # the polymer's load follows the fluid velocity, which this path defers
    if any(s.quadrature is not None for s in solver.solids):
        return False  # the fluid stress couples the solid rows to the whole fluid
    blocks = 2 + 3 * len(solver.solids) + (1 if solver.fluid.closed else 0)
    if len(solver._unknowns) != blocks:
        return False  # blocks this path does not know (v, p, solids, the mean multiplier)
    n = sum(sum(v for k, v in s.dofs().items() if k != "multiplier_points") for s in solver.solids)
    return n <= MAX_SCHUR


class FluidSchur(GreenColumns):
    """The Schur complement on the solids' unknowns, with the fluid factorised once.

    Args:
        solver: The :class:`fsi_dlm.engine.solver.DLMSolver` (its blocks, layout, coupling).

    Attributes:
        green_columns: Columns of ``F^-1`` computed so far.
        schur_size: Unknowns of the Schur complement.

    Raises:
        ValueError: If the fluid block is not symmetric.

    Note:
        Collective.
    """

    prefix = "fsi_dlm_schur_"

    def __init__(self, solver):
        self.solver = solver
        self.comm = comm = solver.comm
        self.timings = solver.timings
        lin = solver.linear
        self.layout = lay = lin.layout
        nb = len(solver._unknowns)
        self.fluid_blocks = [0, 1] + ([nb - 1] if solver.fluid.closed else [])
        self.solid_blocks = [b for b in range(nb) if b not in self.fluid_blocks]
        self._fpos = {b: k for k, b in enumerate(self.fluid_blocks)}
        self.flayout = FlatLayout([solver._unknowns[b] for b in self.fluid_blocks], comm)
        # the solids' unknowns: flat global indices, every process's, sorted
        r0 = lin.x.getOwnershipRange()[0]
        mine = np.concatenate(
            [r0 + np.arange(lay.offsets[b], lay.offsets[b + 1]) for b in self.solid_blocks]
        ).astype(np.int64)
        self._mine = mine
        (self.sidx,) = gather(comm, mine)
        order = np.argsort(self.sidx)
        self.sidx = self.sidx[order]
        self.schur_size = self.sidx.size
        self._mine_pos = np.searchsorted(self.sidx, mine)
        # the fluid matrix, factorised once
        with self.timings.phase("factorisation"):
            blocks = solver._fixed_blocks(False)
            F = assembly.nest_matrix(
                [[blocks[r][c] for c in self.fluid_blocks] for r in self.fluid_blocks], comm
            )
            F.convert(PETSc.Mat.Type.AIJ)
            if not F.isSymmetric(1e-12 * F.norm(PETSc.NormType.INFINITY)):
                F.destroy()
                raise ValueError("the fluid block is not symmetric")
            self.F = F
            self.ksp = ksp = PETSc.KSP().create(comm)
            ksp.setOptionsPrefix(self.prefix)
            with scoped_options(self.prefix, SOLVER_OPTIONS["lu"]):
                ksp.setFromOptions()
                ksp.setOperators(F)
                ksp.setUp()
        self.yf, self.bf = F.createVecs()
        self._w: np.ndarray | None = None  # F^-1 b_f (local)
        self._bf_w: np.ndarray | None = None  # the b_f it is of
        self.gidx = np.zeros(0, dtype=np.int64)  # fluid indices of the columns of G, sorted
        self.G = np.zeros((0, 0))
        self.green_columns = 0
        self._Gd: PETSc.Mat | None = None  # G as a PETSc matrix (sequential, dense)
        self._lu: PETSc.Mat | None = None  # the factorised Schur complement
        self.schur_factorisations = 0
        self._last: np.ndarray | None = None  # the solids' unknowns of the last solve
        self._last_change = np.inf
        self._lu_stale = True
        self._base: tuple | None = None  # (C, fixed part, fixed part - C)
        self._halo_tree = None
        self._seq: tuple | None = None  # parallel: process 0's copy of F and its factor
        self._fixed_key = None
        self._S0: np.ndarray | None = None
        self._couple_key: list | None = None
        self._couple = None

    def destroy(self) -> None:
        """Free the fluid factorisation(s)."""
        for obj in (self.ksp, self.F, self.yf, self.bf, *(self._seq or ())):
            if obj is not None:
                obj.destroy()

    # -- indices -----------------------------------------------------------------------
    def _dense(self, block: int, index: np.ndarray) -> np.ndarray:
        """Positions in the Schur complement of block-global indices of a solid block."""
        return np.searchsorted(self.sidx, self.layout.flat_index(block, index))

    def _fluid(self, block: int, index: np.ndarray) -> np.ndarray:
        """Global indices in the fluid system of block-global indices of a fluid block."""
        return self.flayout.flat_index(self._fpos[block], index)

    # -- the pieces of the Schur complement ----------------------------------------------
    def _solid_triplets(self, parts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense ``(row, col, value)`` of the solid-solid parts ``(rb, cb, coo)`` (this process)."""
        rows, cols, vals = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [[]]
        for rb, cb, (r, c, v) in parts:
            if rb in self._fpos or cb in self._fpos:
                continue
            keep = (r >= 0) & (c >= 0)
            rows.append(self._dense(rb, r[keep]))
            cols.append(self._dense(cb, c[keep]))
            vals.append(np.asarray(v)[keep])
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals).astype(float)

    def _add(self, S: np.ndarray, r: np.ndarray, c: np.ndarray, v: np.ndarray) -> None:
        """Add triplets (of every process) into the dense ``S``, repeated entries summed."""
        r, c, v = gather(self.comm, r, c, v)
        where, inverse = np.unique(r * S.shape[0] + c, return_inverse=True)
        S.ravel()[where] += np.bincount(inverse, weights=v, minlength=where.size)

    def _fixed_part(self) -> np.ndarray:
        """The solid-solid blocks of the fixed matrix, dense (kept while the key holds)."""
        key = self.solver._key(False)
        if self._S0 is None or key != self._fixed_key:
            blocks = self.solver._fixed_blocks(False)
            parts = [
                (rb, cb, csr_coo(blocks[rb][cb]))
                for rb in self.solid_blocks
                for cb in self.solid_blocks
                if blocks[rb][cb] is not None
            ]
            n = self.schur_size
            self._S0 = np.zeros((n, n))
            self._add(self._S0, *self._solid_triplets(parts))
            self._fixed_key = key
        return self._S0

    def _coupling(self, groups: dict[str, list]) -> tuple:
        """``A_sf G A_fs`` (dense) and ``A_sf``, ``A_fs`` of the fluid-solid parts of the groups."""
        fp = self._fpos
        key = [p for p in groups.values() if any((rb in fp) != (cb in fp) for rb, cb, _ in p)]
        old = self._couple_key
        if old is not None and len(old) == len(key) and all(a is b for a, b in zip(old, key)):
            return self._couple
        fs = ([], [], [])  # fluid row, dense col, value
        sf = ([], [], [])  # dense row, fluid col, value
        for parts in key:
            for rb, cb, (r, c, v) in parts:
                fr, fc = rb in self._fpos, cb in self._fpos
                if fr == fc:
                    continue
                keep = (r >= 0) & (c >= 0)
                r, c, v = r[keep], c[keep], np.asarray(v, dtype=float)[keep]
                if fr:
                    for lst, a in zip(fs, (self._fluid(rb, r), self._dense(cb, c), v)):
                        lst.append(a)
                else:
                    for lst, a in zip(sf, (self._dense(rb, r), self._fluid(cb, c), v)):
                        lst.append(a)
        empty = [np.zeros(0, dtype=np.int64)] * 2 + [np.zeros(0)]
        fs = gather(self.comm, *[np.concatenate(x) if x else e for x, e in zip(fs, empty)])
        sf = gather(self.comm, *[np.concatenate(x) if x else e for x, e in zip(sf, empty)])
        need = np.union1d(fs[0], sf[1])
        if np.setdiff1d(need, self.gidx).size:  # the same on every process
            # with the dofs around the points too: the points move on, a cell at a time
            need = np.union1d(need, self._halo())
        self._ensure(need)
        # C = A_sf G A_fs: X^T = A_fs^T G (sparse times dense), then (A_sf X)^T = X^T A_sf^T
        n = self.schur_size
        cols_fs = np.unique(fs[1])
        AT = PETSc.Mat().createAIJ((cols_fs.size, self.gidx.size), comm=PETSc.COMM_SELF)
        AT.setPreallocationCOO(
            np.searchsorted(cols_fs, fs[1]).astype(PETSc.IntType),
            np.searchsorted(self.gidx, fs[0]).astype(PETSc.IntType),
        )
        AT.setValuesCOO(np.ascontiguousarray(fs[2]), PETSc.InsertMode.ADD_VALUES)
        AT.assemble()
        XTm = AT.matMult(self._Gd)
        XT = XTm.getDenseArray(readonly=True)  # (cols_fs, gidx)
        rows_sf = np.unique(sf[0])
        order = np.argsort(sf[0], kind="stable")
        rpos = np.searchsorted(rows_sf, sf[0][order])
        starts = np.flatnonzero(np.r_[True, np.diff(rpos) > 0])
        YT = np.add.reduceat(
            XT[:, np.searchsorted(self.gidx, sf[1][order])] * sf[2][order], starts, axis=1
        )
        C = np.zeros((n, n))
        C[np.ix_(rows_sf, cols_fs)] = YT.T
        for obj in (AT, XTm):
            obj.destroy()
        self._couple_key, self._couple = key, (C, fs, sf)
        return self._couple

    def _ensure(self, idx: np.ndarray) -> None:
        """Add the columns of ``F^-1`` at the fluid indices ``idx`` that ``G`` lacks."""
        new = np.setdiff1d(idx, self.gidx)
        if new.size == 0:
            return
        if self.gidx.size + new.size > MAX_GREEN:
            if idx.size > MAX_GREEN:
                raise SchurSizeError(
                    f"the points need {idx.size} columns of F^-1, more than {MAX_GREEN}"
                )
            self.gidx, self.G = np.zeros(0, dtype=np.int64), np.zeros((0, 0))  # start afresh
            new = idx
        t0 = time.perf_counter()
        with self.timings.phase("green columns"):
            old = self.gidx
            allidx = np.union1d(old, new)
            q = new.size
            po, pn = np.searchsorted(allidx, old), np.searchsorted(allidx, new)
            cols = self._inverse_entries(allidx, new)
            if cols is None:  # no PETSc library to call: batched solves
                cols = self._solved_columns(allidx, new)
            if old.size == 0:
                G = cols
                G += G.T  # symmetric to round-off: exactly
                G *= 0.5
            else:
                G = np.zeros((allidx.size, allidx.size))
                G[np.ix_(po, po)] = self.G
                G[:, pn] = cols
                # F is symmetric: the new rows at the old columns are the new columns' transposes
                G[np.ix_(pn, po)] = G[np.ix_(po, pn)].T
                nn = np.ix_(pn, pn)
                G[nn] = 0.5 * (G[nn] + G[nn].T)  # symmetric to round-off: exactly
            self.G, self.gidx = G, allidx
            if self._Gd is not None:
                self._Gd.destroy()
            # G is symmetric: its row-major array is its column-major one
            self._Gd = PETSc.Mat().createDense(G.shape, array=G, comm=PETSc.COMM_SELF)
            self._Gd.assemble()
            self.green_columns += q
        if self.comm.rank == 0:
            logger.debug(
                "Schur: %d columns of F^-1 added (%d in all, %.2f s)",
                q,
                allidx.size,
                time.perf_counter() - t0,
            )

    # -- solving -----------------------------------------------------------------------
    def _fluid_solve(self, rhs: np.ndarray) -> np.ndarray:
        """``F^-1 rhs`` (local arrays of the fluid system)."""
        self.bf.getArray()[:] = rhs
        with self.timings.phase("solve"):
            self.ksp.solve(self.bf, self.yf)
        return self.yf.getArray(readonly=True).copy()

    def _split(self, b: PETSc.Vec) -> tuple[np.ndarray, np.ndarray]:
        """The fluid part (local) and the solids' part (dense, all processes) of a flat vector."""
        a, off = b.getArray(readonly=True), self.layout.offsets
        bf = np.concatenate([a[off[k] : off[k + 1]] for k in self.fluid_blocks])
        sloc = np.concatenate([a[off[k] : off[k + 1]] for k in self.solid_blocks])
        bs = np.zeros(self.schur_size)
        pos, vals = gather(self.comm, self._mine_pos, sloc)
        bs[pos] = vals
        return bf, bs

    def solids(self, groups: dict[str, list], b: PETSc.Vec) -> np.ndarray:
        """Solve the Schur complement for the solids' unknowns (dense, on every process).

        Args:
            groups: The coupling groups' parts (block numbering, full triplets).
            b: The flat right-hand side.
        """
        bf, bs = self._split(b)
        with self.timings.phase("schur"):
            C, _, sf = self._coupling(groups)
            if self._bf_w is None or not np.array_equal(bf, self._bf_w):
                self._w, self._bf_w = self._fluid_solve(bf), bf.copy()
            S0 = self._fixed_part()
            if self._base is None or self._base[0] is not C or self._base[1] is not S0:
                self._base = (C, S0, S0 - C)
            S = self._base[2].copy()
            for parts in groups.values():
                self._add(S, *self._solid_triplets(parts))
            # b_s - A_sf w
            r0, r1 = self.F.getOwnershipRange()
            here = (sf[1] >= r0) & (sf[1] < r1)
            wr = np.bincount(
                sf[0][here],
                weights=sf[2][here] * self._w[sf[1][here] - r0],
                minlength=self.schur_size,
            )
            g = bs - (self.comm.allreduce(wr, op=MPI.SUM) if self.comm.size > 1 else wr)
            last = self._last
            if last is None or self._lu_stale:
                self._factor(S)
                s = self._lu_solve(g)
                self._last_change = np.inf
            else:  # a chord step: the step's factorisation, the current residual
                change = self._lu_solve(g - S @ last)
                size = np.linalg.norm(change)
                if size > CHORD_RATE * self._last_change:
                    self._lu_stale = True  # contracting slowly: a fresh LU next time
                self._last_change = size
                s = last + change
            self._last = s
            return s

    def begin(self) -> None:
        """A new step (or a retried one): its first solve factorises the Schur complement."""
        self._last, self._lu_stale = None, True

    def _factor(self, S: np.ndarray) -> None:
        if self._lu is not None:
            self._lu.destroy()
        self._S_array = np.asfortranarray(S)
        self._lu = PETSc.Mat().createDense(S.shape, array=self._S_array, comm=PETSc.COMM_SELF)
        self._lu.assemble()
        rows, cols = self._lu.getOrdering(PETSc.Mat.OrderingType.NATURAL)
        self._lu.factorLU(rows, cols)
        self._lu_stale = False
        self.schur_factorisations += 1

    def _lu_solve(self, g: np.ndarray) -> np.ndarray:
        b = PETSc.Vec().createWithArray(np.ascontiguousarray(g, dtype=float), comm=PETSc.COMM_SELF)
        x = b.duplicate()
        self._lu.solve(b, x)
        out = x.getArray(readonly=True).copy()
        b.destroy()
        x.destroy()
        return out

    def fluid(self, groups: dict[str, list], b: PETSc.Vec, s: np.ndarray, x: PETSc.Vec) -> None:
        """The fluid for the solids' ``s``, ``F^-1 (b_f - A_fs s)``; both into the flat ``x``."""
        bf, _ = self._split(b)
        _, fs, _ = self._coupling(groups)
        r0, r1 = self.F.getOwnershipRange()
        here = (fs[0] >= r0) & (fs[0] < r1)
        bf -= np.bincount(fs[0][here] - r0, weights=fs[2][here] * s[fs[1][here]], minlength=bf.size)
        y = self._fluid_solve(bf)
        xa, off = x.getArray(), self.layout.offsets
        i = 0
        for k in self.fluid_blocks:
            n = off[k + 1] - off[k]
            xa[off[k] : off[k + 1]] = y[i : i + n]
            i += n
        self.into_solids(s, x)

    def into_solids(self, s: np.ndarray, x: PETSc.Vec) -> None:
        """The solids' unknowns ``s`` (dense) into their places in the flat ``x``."""
        xa, off = x.getArray(), self.layout.offsets
        sloc = s[self._mine_pos]
        i = 0
        for k in self.solid_blocks:
            n = off[k + 1] - off[k]
            xa[off[k] : off[k + 1]] = sloc[i : i + n]
            i += n
