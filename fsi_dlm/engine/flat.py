# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The flat numbering of a block system, and a matrix that is a sum of matrices.

:class:`FlatLayout` numbers the unknowns of a block system the way
``MatConvert`` numbers a MatNest converted to AIJ (each process's rows block
after block), so that block vectors and matrix blocks given by triplets can
be put into one flat (AIJ) system; :class:`SumOperator` is a fixed AIJ matrix
plus small changing ones, applied without forming the sum. Both are the
tools of :class:`fsi_dlm.engine.linear_system.BlockSystem`, which owns one of each.
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

from fsi_dlm.fem.coupling import COO

__all__ = ["FlatLayout", "SumOperator", "flat_coo"]


class FlatLayout:
    """Copies between the blocks of a nest vector and one flat (AIJ-ordered) vector.

    ``MatConvert`` of a MatNest to AIJ orders the rows of each process block by
    block (the default nest index sets), so the flat local array is the
    concatenation of the blocks' local arrays. MUMPS solves about four times
    faster on flat vectors than through VecNest, so the system is solved in
    this layout.

    Args:
        blocks: The block vectors (e.g. the solution functions' PETSc vectors).
        comm: Their communicator (for :meth:`flat_index`).

    Note:
        Collective.
    """

    def __init__(self, blocks: list[PETSc.Vec], comm: MPI.Comm = MPI.COMM_WORLD):
        sizes = [v.getLocalSize() for v in blocks]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        #: ``(local, global)`` size of the flat vector
        self.size = (int(self.offsets[-1]), comm.allreduce(int(self.offsets[-1])))
        # every process's local block sizes: (nprocs, nblocks)
        all_sizes = np.array(comm.allgather(sizes), dtype=np.int64).reshape(comm.size, -1)
        zero = np.zeros((1, all_sizes.shape[1]), dtype=np.int64)
        self._block_starts = np.vstack([zero, np.cumsum(all_sizes, axis=0)])  # (nprocs+1, nb)
        flat = all_sizes.sum(axis=1)
        self._flat_starts = np.concatenate([[0], np.cumsum(flat)])[:-1]
        self._local_offsets = np.hstack(
            [np.zeros((comm.size, 1), dtype=np.int64), np.cumsum(all_sizes, axis=1)[:, :-1]]
        )

    def block_size(self, block: int) -> tuple[int, int]:
        """``(local, global)`` size of block ``block`` (its PETSc layout)."""
        local = int(self.offsets[block + 1] - self.offsets[block])
        return local, int(self._block_starts[-1, block])

    def flat_index(self, block: int, index: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        """Global flat indices of global indices of block ``block`` (negative ones stay -1).

        Works for indices owned by any process: the flat matrix numbers each
        process's rows block after block.
        """
        index = np.asarray(index, dtype=np.int64)
        starts = self._block_starts[:, block]
        # flat = block index + shift of the owning process
        shift = self._flat_starts + self._local_offsets[:, block] - starts[:-1]
        if shift.size == 1:
            flat = index + shift[0]
        else:
            owner = np.searchsorted(starts, index, side="right") - 1
            flat = index + shift[np.clip(owner, 0, shift.size - 1)]
        flat[index < 0] = -1
        return flat

    def to_flat(self, blocks: list[PETSc.Vec], flat: PETSc.Vec) -> None:
        """Copy the owned entries of ``blocks`` into ``flat``."""
        a = flat.getArray()
        for v, o0, o1 in zip(blocks, self.offsets[:-1], self.offsets[1:]):
            a[o0:o1] = v.getArray(readonly=True)

    def from_flat(self, flat: PETSc.Vec, blocks: list[PETSc.Vec]) -> None:
        """Copy ``flat`` into the owned entries of ``blocks`` (ghosts not updated)."""
        a = flat.getArray(readonly=True)
        for v, o0, o1 in zip(blocks, self.offsets[:-1], self.offsets[1:]):
            v.getArray()[:] = a[o0:o1]


def flat_coo(layout: FlatLayout, parts: list[tuple[int, int, COO]]) -> COO:
    """Triplets of several blocks in the flat numbering of ``layout``.

    Args:
        layout: The flat layout of the system.
        parts: ``(row_block, col_block, (rows, cols, vals))`` with block-global indices.
    """
    if not parts:
        e = np.zeros(0, dtype=np.int64)
        return e, e.copy(), np.zeros(0)
    rows = [layout.flat_index(rb, coo[0]) for rb, _, coo in parts]
    cols = [layout.flat_index(cb, coo[1]) for _, cb, coo in parts]
    vals = [np.asarray(coo[2], dtype=np.float64) for _, _, coo in parts]
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


class SumOperator:
    """``A + C_1 + C_2 + ...`` as a PETSc (Python) matrix: a fixed AIJ matrix plus small ones.

    Krylov products need only ``A x + sum_i C_i x``; summing them into one
    AIJ matrix (a copy of the whole system) is needed only for a factorisation.

    Args:
        A: The fixed part.
        Cs: The changing parts (same layout); :attr:`Cs` may be replaced.
    """

    def __init__(self, A: PETSc.Mat, Cs: list[PETSc.Mat]):
        # The context holds the matrices, not this object: a context that refers
        # back to ``self.mat`` makes a cycle through PETSc that Python's garbage
        # collector cannot see, and every solver built would leak its matrices
        # (and their MPI communicators, of which MPICH has 2048).
        self._ctx = _SumContext(A, list(Cs))
        self.mat = PETSc.Mat().createPython(A.getSizes(), self._ctx, comm=A.getComm())
        self.mat.setUp()

    @property
    def A(self) -> PETSc.Mat:
        """The fixed part."""
        return self._ctx.A

    @property
    def Cs(self) -> list[PETSc.Mat]:
        """The changing parts."""
        return self._ctx.Cs

    @Cs.setter
    def Cs(self, Cs: list[PETSc.Mat]) -> None:
        self._ctx.Cs = list(Cs)

    def assembled(self, subset: bool = False, out: PETSc.Mat | None = None) -> PETSc.Mat:
        """``A + sum_i C_i`` as one AIJ matrix.

        Args:
            subset: The sparsity of every ``C_i`` lies within that of ``A``: the
                sum is an in-place add into a copy of ``A`` (several times faster
                than forming a new sparsity).
            out: A matrix with the sparsity of ``A`` (an earlier sum with
                ``subset``) to refill instead of a new one; implies ``subset``.

        Note:
            Collective.
        """
        Structure = PETSc.Mat.Structure
        if out is None:
            S = self.A.copy()
        else:
            S = out
            self.A.copy(S, structure=Structure.SAME_NONZERO_PATTERN)
        if subset or out is not None:  # the C_i add into A's sparsity
            pattern = Structure.SUBSET_NONZERO_PATTERN
        else:
            pattern = Structure.DIFFERENT_NONZERO_PATTERN
        for C in self.Cs:
            S.axpy(1.0, C, structure=pattern)
        return S

    def destroy(self) -> None:
        """Free the Python matrix (not ``A`` or ``C``)."""
        self.mat.destroy()


class _SumContext:
    """The petsc4py context of :class:`SumOperator`'s matrix: ``y = A x + sum_i C_i x``."""

    def __init__(self, A: PETSc.Mat, Cs: list[PETSc.Mat]):
        self.A, self.Cs = A, Cs

    def mult(self, mat: PETSc.Mat, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.A.mult(x, y)
        for C in self.Cs:
            C.multAdd(x, y, y)
