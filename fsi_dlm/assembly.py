# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The 5 x 5 block system of eq. (29) as a PETSc MatNest.

Unknown order: fluid velocity ``v``, fluid pressure ``p``, solid displacement
(increment in pseudo-time, total in steady mode) ``u``, solid pressure ``p_s``,
multipliers ``lambda``. The matrix is::

    [ K_f   G_f   0     0     N_f  ]
    [ G_f^T 0     0     0     0    ]
    [ I     P     K_s   G_s  -N_s  ]
    [ 0     0     G_s^T 0     0    ]
    [ N_f^T 0    -N_s^T/dt 0  Z    ]

with the pressures themselves as unknowns (the paper writes ``-p``). The
multipliers share the solid's vector Q1 dofs; ``N_s`` is the 0/1 diagonal of
the nodes that carry one and ``Z`` the identity on the others (their
multiplier is zero), which keeps every block on a dolfinx index map. In steady
mode the ``-N_s^T/dt`` block is absent: the constraint is ``N_f^T v = 0``.

The fluid and solid blocks come from the UFL forms in :mod:`fsi_dlm.forms`
and are assembled once (the solid is linear and written on its reference
configuration) and converted, once, into one AIJ matrix (:class:`FlatLayout`
numbering). The coupling blocks (``N_f``, ``N_f^T``; ``I``, ``P`` for SV
sets) are rebuilt from triplets whenever the points move, as small AIJ
matrices in the same numbering (:func:`flat_coo`; one for the multiplier
blocks, one for the fluid-stress blocks); Krylov products use the sum
without forming it (:class:`SumOperator`), and only a factorisation
assembles it.
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import dolfinx.fem.petsc
import dolfinx.la.petsc
from dolfinx import fem
from fsi_dlm.coupling import COO

__all__ = [
    "FlatLayout",
    "SumOperator",
    "coo_matrix",
    "diagonal_matrix",
    "flat_coo",
    "layout",
    "nest_matrix",
    "zero_vector",
]


def layout(V: fem.FunctionSpace) -> tuple[int, int]:
    """PETSc ``(local, global)`` size of a (blocked) space's dofs."""
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    return imap.size_local * bs, imap.size_global * bs


def coo_matrix(
    comm: MPI.Comm,
    coo: COO,
    rows: tuple[int, int],
    cols: tuple[int, int],
    A: PETSc.Mat | None = None,
) -> PETSc.Mat:
    """An AIJ matrix from coordinate triplets with global indices.

    Entries in rows owned by another process are sent there; repeated entries
    are summed; entries with a negative index are dropped (Dirichlet dofs).

    Args:
        comm: Communicator.
        coo: ``(rows, cols, vals)``.
        rows: ``(local, global)`` row layout.
        cols: ``(local, global)`` column layout.
        A: A matrix built before from triplets with the same indices, to refill
            (keeps the sparsity and the communication pattern).

    Note:
        Collective.
    """
    r, c, v = coo
    if A is None:
        A = PETSc.Mat().create(comm)
        A.setSizes([rows, cols])
        A.setType(PETSc.Mat.Type.AIJ)
        A.setPreallocationCOO(r.astype(PETSc.IntType), c.astype(PETSc.IntType))
    A.setValuesCOO(np.ascontiguousarray(v, dtype=PETSc.ScalarType), PETSc.InsertMode.INSERT_VALUES)
    A.assemble()
    return A


def diagonal_matrix(
    comm: MPI.Comm, values: npt.NDArray[np.float64], size: tuple[int, int]
) -> PETSc.Mat:
    """A square AIJ matrix with the given owned diagonal values (zeros stored too)."""
    n_local = size[0]
    indptr = np.arange(n_local + 1, dtype=PETSc.IntType)
    start = comm.exscan(n_local) or 0
    indices = np.arange(start, start + n_local, dtype=PETSc.IntType)
    A = PETSc.Mat().createAIJ(
        [size, size], csr=(indptr, indices, np.asarray(values, dtype=PETSc.ScalarType)), comm=comm
    )
    A.assemble()
    return A


def zero_vector(V: fem.FunctionSpace) -> PETSc.Vec:
    """A zero PETSc vector on the dof layout of ``V`` (ghosted)."""
    b = dolfinx.la.petsc.create_vector([(V.dofmap.index_map, V.dofmap.index_map_bs)])
    b.set(0.0)
    return b


def assemble_block(a: fem.Form, bcs: list[fem.DirichletBC], diag: float = 1.0) -> PETSc.Mat:
    """Assemble one block with Dirichlet rows/columns zeroed (``diag`` on diagonal blocks)."""
    A = dolfinx.fem.petsc.assemble_matrix(a, bcs=bcs, diag=diag)
    A.assemble()
    return A


def nest_matrix(blocks: list[list[PETSc.Mat | None]], comm: MPI.Comm) -> PETSc.Mat:
    """The MatNest of a 5 x 5 list of blocks (``None`` for zero blocks).

    Note:
        Collective.
    """
    A = PETSc.Mat().createNest(blocks, comm=comm)
    A.assemble()
    return A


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

    The system matrix of a pseudo-time step is the fixed part (fluid, solid
    and solid-multiplier blocks) plus the coupling blocks at the current
    points. Krylov products need only ``A x + sum_i C_i x``; summing them into
    one AIJ matrix (a copy of the whole system) is needed only for a
    factorisation.

    Args:
        A: The fixed part.
        Cs: The changing parts (same layout); :attr:`Cs` may be replaced.
    """

    def __init__(self, A: PETSc.Mat, Cs: list[PETSc.Mat]):
        self.A, self.Cs = A, list(Cs)
        self.mat = PETSc.Mat().createPython(A.getSizes(), _SumContext(self), comm=A.getComm())
        self.mat.setUp()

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

    def __init__(self, op: SumOperator):
        self.op = op

    def mult(self, mat: PETSc.Mat, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.op.A.mult(x, y)
        for C in self.op.Cs:
            C.multAdd(x, y, y)
