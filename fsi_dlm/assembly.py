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
configuration); the coupling blocks are rebuilt from triplets whenever the
multiplier points move.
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
    "coo_matrix",
    "diagonal_matrix",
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
    """

    def __init__(self, blocks: list[PETSc.Vec]):
        sizes = [v.getLocalSize() for v in blocks]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)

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
