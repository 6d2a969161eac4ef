# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The linear algebra of a DLM/FD step, in one place.

:class:`BlockSystem` owns the block system of eq. (29) for any number of
solids: its flat numbering (a :class:`fsi_dlm.engine.flat.FlatLayout`), the *fixed* part (every
block that does not change while the points move, converted once from a
MatNest into one AIJ matrix), the *coupling* part (small AIJ matrices in the
same numbering, one per group of coupling blocks, refilled in place while
their sparsity holds), the MUMPS factorisation and the rule that decides
when to reuse it. The solver loop (:mod:`fsi_dlm.engine.solver`) only hands it the
blocks and asks it to solve.

Strategies (``SOLVER_OPTIONS``): ``lu`` factorises every system; ``reuse``
(and ``blr``, with MUMPS block low-rank compression) keep an earlier
factorisation as the preconditioner of FGMRES, whose products are those of
the current matrix (:class:`SumOperator`, fixed + coupling, never formed),
and refactorise when a Krylov solve fails, or needs more than
``REFACTOR_ITERATIONS`` iterations and more time than the factorisation
took. While the points keep their cells, the factorised matrix is refilled
in place (MUMPS repeats only the numerical factorisation). Each Krylov solve
starts from the last solution plus the next change predicted from the last
ones (:meth:`BlockSystem._extrapolate`).

The strategies' PETSc options, :func:`~fsi_dlm.engine.solver_options.scoped_options`
and :func:`~fsi_dlm.engine.solver_options.fresh_lu` are in
:mod:`fsi_dlm.engine.solver_options`.
"""

import logging
import time

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

from fsi_dlm.engine.flat import FlatLayout, SumOperator, flat_coo
from fsi_dlm.engine.solver_options import (
    KRYLOV_OPTIONS,
    SOLVER_OPTIONS,
    fresh_lu,
    scoped_options,
)
from fsi_dlm.fem import assembly
from fsi_dlm.fem.coupling import COO
from fsi_dlm.timing import Timings

__all__ = ["BlockSystem", "FlatLayout", "SumOperator"]

logger = logging.getLogger(__name__)

#: Krylov iterations above which ``reuse``/``blr`` refactorise (if that solve also
#: took longer than the factorisation).
REFACTOR_ITERATIONS = 12

#: Number of earlier changes the initial guess of a Krylov solve is predicted from.
GUESS_CHANGES = 2


def _same_indices(old: tuple | None, new: tuple) -> bool:
    """Whether two ``(rows, cols)`` triplet index pairs are the same (on this process)."""
    return old is not None and (
        old is new or (np.array_equal(old[0], new[0]) and np.array_equal(old[1], new[1]))
    )


class BlockSystem:
    """The block system: flat numbering, fixed and coupling parts, factorisation and its reuse.

    Args:
        unknowns: The PETSc vectors of the unknowns, block by block (their
            local sizes define the flat numbering).
        comm: Communicator.
        strategy: A key of :data:`~fsi_dlm.engine.solver_options.SOLVER_OPTIONS`.
        petsc_options: Extra options (prefix ``fsi_dlm_``) over the strategy's.
        timings: Where the phases ``assembly``, ``factorisation`` and ``solve`` go.

    Attributes:
        layout: The :class:`FlatLayout`.
        x: The flat solution of the last solve (the next initial guess).
        factorisations: How many factorisations so far.
        krylov_iterations: How many Krylov iterations so far.

    Note:
        Collective.
    """

    prefix = "fsi_dlm_"

    def __init__(
        self,
        unknowns: list[PETSc.Vec],
        comm: MPI.Comm,
        strategy: str = "reuse",
        petsc_options: dict[str, object] | None = None,
        timings: Timings | None = None,
    ):
        self.comm = comm
        self.strategy = strategy
        self.timings = timings if timings is not None else Timings()
        self.layout = FlatLayout(unknowns, comm)
        self._blocks: list[list[PETSc.Mat | None]] | None = None  # the fixed blocks
        self._key = None
        self._parts: dict[str, list[tuple[int, int, COO]]] = {}  # coupling, block numbering
        self._C: dict[str, PETSc.Mat] = {}  # coupling groups in the flat numbering
        self._C_index: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._fixed: PETSc.Mat | None = None  # fixed blocks with the coupling's sparsity
        self._fixed_pattern: dict[str, tuple] = {}
        self._fixed_builds = 0
        self._op: SumOperator | None = None
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix(self.prefix)
        self._options = {**SOLVER_OPTIONS[strategy], **(petsc_options or {})}
        with scoped_options(self.prefix, self._options):
            self.ksp.setFromOptions()
        self.ksp.setInitialGuessNonzero(strategy != "lu")
        # a direct solve with the same factorisation, right after it is computed
        self._direct = PETSc.KSP().create(comm)
        self._direct.setType("preonly")
        self._direct.setPC(self.ksp.getPC())
        self._P: PETSc.Mat | None = None  # the matrix whose factorisation the KSP holds
        self._P_build = -1  # which build of the fixed matrix _P is a copy of
        self._refactor_due = False
        self._factor_seconds = 0.0
        self.factorisations = 0
        self.krylov_iterations = 0
        self.x = PETSc.Vec().createMPI(self.layout.size, comm=comm)
        self.x.set(0.0)
        self.b = self.x.duplicate()
        self._history: list[np.ndarray] = []
        self._solves = 0
        self.rtol = KRYLOV_OPTIONS["ksp_rtol"]

    # -- the parts -------------------------------------------------------------------------
    def set_fixed(self, key: object, blocks: list[list[PETSc.Mat | None]]) -> None:
        """The fixed blocks (a square list of lists, ``None`` for zero blocks).

        Converted to AIJ once per ``key`` (e.g. steady or pseudo-time); calling
        again with the same key does nothing.

        Note:
            Collective.
        """
        if key == self._key and self._blocks is not None:
            return
        with self.timings.phase("assembly"):
            self._blocks, self._key = blocks, key
            self._fixed_with_coupling(rebuild=True)

    def set_coupling(self, group: str, parts: list[tuple[int, int, COO]], new: bool) -> None:
        """Put a group of coupling blocks into its flat matrix.

        Args:
            group: The group's name (its blocks change together).
            parts: ``(row_block, col_block, triplets)``; with ``new`` False the
                triplets carry values only (``(None, None, vals)``), in the
                order of the last build with ``new``.
            new: Whether the indices are given (and may have changed).

        Note:
            Collective.
        """
        size = self.layout.size
        if not new:
            vals = np.concatenate([coo[2] for _, _, coo in parts])
            assembly.coo_matrix(self.comm, (None, None, vals), size, size, A=self._C[group])
            self._parts[group] = [
                (rb, cb, (old[0], old[1], coo[2]))
                for (rb, cb, old), (_, _, coo) in zip(self._parts[group], parts, strict=True)
            ]
            return
        self._parts[group] = [(rb, cb, tuple(coo)) for rb, cb, coo in parts]
        coo = flat_coo(self.layout, parts)
        rows, cols, _ = coo
        same = _same_indices(self._C_index.get(group), (rows, cols))
        if self.comm.allreduce(same, op=MPI.LAND):
            assembly.coo_matrix(self.comm, coo, size, size, A=self._C[group])
            return
        if group in self._C:
            self._C[group].destroy()
        self._C[group] = assembly.coo_matrix(self.comm, coo, size, size)
        self._C_index[group] = (rows, cols)
        if self._op is not None:
            self._op.Cs = list(self._C.values())

    def _fixed_with_coupling(self, rebuild: bool = False) -> PETSc.Mat:
        """The fixed blocks as AIJ with the coupling's sparsity (stored zeros there).

        Fixed + coupling is then a cheap in-place sum while the points keep
        their cells. Rebuilt when the coupling sparsity has changed and a sum
        must be formed.
        """
        if rebuild or self._fixed is None:
            if self._fixed is not None:
                self._fixed.destroy()
            # the whole system at the current points, converted from a nest (one pass),
            # then the coupling taken out again: zeros stored where the coupling goes
            blocks = [list(row) for row in self._blocks]
            extra, apart = [], []  # temporary coupling blocks; groups added by a sum
            for group, parts in self._parts.items():
                slots = [(rb, cb) for rb, cb, _ in parts]
                if len(set(slots)) < len(slots) or any(blocks[r][c] for r, c in slots):
                    apart.append(group)  # its blocks overlap the fixed ones (tangents)
                    continue
                for rb, cb, coo in parts:
                    M = assembly.coo_matrix(
                        self.comm, coo, self.layout.block_size(rb), self.layout.block_size(cb)
                    )
                    blocks[rb][cb] = M
                    extra.append(M)
            A = assembly.nest_matrix(blocks, self.comm)
            A.convert(PETSc.Mat.Type.AIJ)  # in place: A becomes AIJ
            for M in extra:
                M.destroy()
            Structure = PETSc.Mat.Structure
            if apart:  # one sum of all of them: each sum with a new pattern copies all of A
                coos = [flat_coo(self.layout, self._parts[g]) for g in apart]
                size = self.layout.size
                M = assembly.coo_matrix(
                    self.comm, tuple(np.concatenate(c) for c in zip(*coos)), size, size
                )
                A.axpy(1.0, M, structure=Structure.DIFFERENT_NONZERO_PATTERN)
                M.destroy()
            for C in self._C.values():
                A.axpy(-1.0, C, structure=Structure.SUBSET_NONZERO_PATTERN)
            self._fixed = A
            self._fixed_pattern = dict(self._C_index)
            self._fixed_builds += 1
            if self._op is not None:
                self._op.destroy()
            self._op = SumOperator(self._fixed, list(self._C.values()))
        self._op.Cs = list(self._C.values())
        return self._fixed

    def _same_sparsity(self) -> bool:
        """Whether the coupling has the sparsity the fixed matrix holds (on every process)."""
        same = self._fixed_pattern.keys() == self._C_index.keys() and all(
            _same_indices(self._fixed_pattern[g], idx) for g, idx in self._C_index.items()
        )
        return bool(self.comm.allreduce(same, op=MPI.LAND))

    def assembled(self) -> PETSc.Mat:
        """A new AIJ matrix: the whole system now (fixed + coupling); the caller destroys it.

        Note:
            Collective.
        """
        if not self._same_sparsity():
            self._fixed_with_coupling(rebuild=True)
        return self._op.assembled(subset=True)

    # -- solving ---------------------------------------------------------------------------
    def set_rtol(self, rtol: float) -> None:
        """Relative tolerance of the next Krylov solves (kept as :attr:`rtol`)."""
        self.rtol = rtol
        if self.strategy != "lu":
            self.ksp.setTolerances(rtol=rtol)

    def coupling_parts(self, group: str) -> list[tuple[int, int, COO]]:
        """The blocks of a coupling group as last set (block numbering, full triplets)."""
        return self._parts[group]

    @property
    def solves(self) -> int:
        """Successful solves so far."""
        return self._solves

    @property
    def groups(self) -> list[str]:
        """The names of the coupling groups set so far."""
        return list(self._C)

    def solve(self, guess_ratio: float = 0.0, extrapolate: bool = True) -> int:
        """Solve the current system for :attr:`b` into :attr:`x`; returns the KSP reason.

        Args:
            guess_ratio: With one earlier change known, the initial guess adds
                this ratio times it (see :meth:`_extrapolate`).
            extrapolate: Predict the initial guess from the last solutions;
                False starts from the last solution (Newton's later iterates).

        Note:
            Collective.
        """
        self._fixed_with_coupling()
        if self.strategy != "lu" and self._solves >= 1 and extrapolate:
            self._extrapolate(guess_ratio)
        reason = self._solve_with(self.b)
        if reason >= 0:
            self._solves += 1
        return reason

    def _extrapolate(self, ratio: float) -> None:
        """Initial guess from the last solutions: the next change predicted from the last ones.

        The pseudo-time (and steady) iterates converge geometrically. The
        next change ``e_k`` is predicted as a combination of the last ``m``
        changes whose coefficients best (least squares) reproduced the last
        change from the ones before it; with one change known,
        ``e_k = ratio e_(k-1)``. The residual is that of the current matrix,
        so the answer is as accurate as before; only the iterations fall.
        """
        m = GUESS_CHANGES
        xf = self.x
        hist = self._history
        hist.insert(0, xf.getArray(readonly=True).copy())
        del hist[m + 2 :]
        if len(hist) < 2:
            return
        e = [hist[i] - hist[i + 1] for i in range(len(hist) - 1)]  # e[0] the last change
        q = min(m, len(e) - 1)
        if q == 0:
            if ratio > 0:
                xf.getArray()[:] += ratio * e[0]
            return
        Ebasis = np.array(e[1 : q + 1])  # fit e[0] ~ sum a_j e[j]
        G = self.comm.allreduce(Ebasis @ Ebasis.T)
        r = self.comm.allreduce(Ebasis @ e[0])
        try:
            coef = np.linalg.lstsq(G, r, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            return
        pred = sum(c * e[j] for j, c in enumerate(coef))
        xf.getArray()[:] += pred

    def refactor_next(self) -> None:
        """Factorise the next system instead of reusing the factorisation."""
        self._refactor_due = True

    def _solve_with(self, b: PETSc.Vec) -> int:
        """Solve for ``b``, reusing the last factorisation where the strategy allows."""
        reuse = self.strategy != "lu" and self._P is not None and not self._refactor_due
        if reuse:
            self.ksp.setOperators(self._op.mat, self._P)
        else:
            self._factorise()
        # a fresh factorisation is exact: solve directly, without Krylov products
        ksp = self.ksp if reuse else self._direct
        t0 = time.perf_counter()
        with self.timings.phase("solve"):
            ksp.solve(b, self.x)
        reason, its = ksp.getConvergedReason(), ksp.getIterationNumber()
        krylov_seconds = self.comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        if reuse and reason < 0:
            logger.debug(
                "Krylov solve failed (reason %d, %d iterations): refactorising", reason, its
            )
            self.krylov_iterations += its
            self._factorise()
            with self.timings.phase("solve"):
                self._direct.solve(b, self.x)
            reason, its = self._direct.getConvergedReason(), self._direct.getIterationNumber()
        elif reuse and its > REFACTOR_ITERATIONS and krylov_seconds > self._factor_seconds:
            # converged, but one Krylov solve now costs more than a factorisation:
            # keep this solution and factorise the next system instead
            logger.debug("Krylov solve took %d iterations: refactorising next time", its)
            self._refactor_due = True
        self.krylov_iterations += its
        logger.debug(
            "linear solve: %d Krylov iterations, %d factorisations so far", its, self.factorisations
        )
        return reason

    def _factorise(self) -> None:
        """Assemble the current matrix and factorise it (the KSP's preconditioner).

        While the points keep the cells of the last factorisation, the
        factorised matrix is refilled in place (same sparsity): MUMPS then
        repeats only the numerical factorisation, not its analysis.
        """
        with self.timings.phase("assembly"):
            same = self._same_sparsity() and self._P_build == self._fixed_builds
            if self._P is not None and same:
                P = self._op.assembled(out=self._P)
            else:
                P = self.assembled()
                self._P_build = self._fixed_builds
        if self._P is not None and self._P is not P:
            self._P.destroy()
        lu = self.strategy == "lu"
        self.ksp.setOperators(P if lu else self._op.mat, P)
        self._P = P
        self._refactor_due = False
        t0 = time.perf_counter()
        with self.timings.phase("factorisation"), scoped_options(self.prefix, self._options):
            self.ksp.setUp()  # MUMPS reads its mat_mumps_* options here
        # the slowest rank's time, so that every rank takes the same decisions
        self._factor_seconds = self.comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        self.factorisations += 1

    def failure(self, reason: int) -> str:
        """Words for a failed linear solve: the KSP reason and MUMPS' INFOG(1), INFOG(2)."""
        if reason == PETSc.KSP.ConvergedReason.DIVERGED_NANORINF:
            return (
                f"NaN or Inf appeared in the linear solve (KSP reason {reason}): the system is "
                "singular or a parameter is extreme; use values of order one relative to each "
                "other (E, eta, dt)"
            )
        try:
            F = self.ksp.getPC().getFactorMatrix()
            infog1, infog2 = F.getMumpsInfog(1), F.getMumpsInfog(2)
        except PETSc.Error:
            infog1 = infog2 = None
        causes = {
            -10: "the matrix is numerically singular (collocation too dense for the fluid mesh, "
            "a multiplier at a pinned node, or a free solid with too few multipliers)",
            -9: "MUMPS ran out of its work space (or the matrix holds Inf); "
            "raise -mat_mumps_icntl_14",
            -8: "MUMPS ran out of its work space; raise -mat_mumps_icntl_14",
            -13: "MUMPS could not allocate memory: the problem is too large for this machine",
            -19: "MUMPS needs more memory than -mat_mumps_icntl_23 allows",
            -20: "MUMPS needs more memory than -mat_mumps_icntl_23 allows",
        }
        cause = causes.get(infog1, "see the MUMPS manual for this INFOG(1) code")
        return (
            f"the linear solve failed (KSP reason {reason}, MUMPS INFOG(1) = {infog1}, "
            f"INFOG(2) = {infog2}): {cause}"
        )

    def direct_solve_seconds(self) -> tuple[float, float]:
        """Time one fresh MUMPS factorisation and one solve of the current system.

        The cost floor of the method, for benchmarks: a new KSP (``preonly``,
        LU, MUMPS with the ``lu`` options) on the assembled matrix of the
        current configuration and right-hand side :attr:`b`.

        Returns:
            ``(factorisation_s, solve_s)``, the maximum over processes.

        Note:
            Collective.
        """
        A = self.assembled()
        x = A.createVecRight()
        ksp, factor_s = fresh_lu(A, self.comm, "fsi_dlm_baseline_")
        t1 = time.perf_counter()
        ksp.solve(self.b, x)
        t2 = time.perf_counter()
        times = (
            self.comm.allreduce(factor_s, op=MPI.MAX),
            self.comm.allreduce(t2 - t1, op=MPI.MAX),
        )
        for obj in (ksp, x, A):
            obj.destroy()
        return times
