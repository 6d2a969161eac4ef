# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Assembly helpers: blocks from UFL forms, AIJ matrices from triplets, nests.

The block system of eq. (29), for one solid (unknowns: fluid velocity ``v``,
fluid pressure ``p``, solid displacement ``u`` (increment in pseudo-time,
total in steady mode), solid pressure ``p_s``, multipliers ``lambda``)::

    [ K_f   G_f   0     0     N_f  ]
    [ G_f^T 0     0     0     0    ]
    [ I     P     K_s   G_s  -N_s  ]
    [ 0     0     G_s^T 0     0    ]
    [ N_f^T 0    -N_s^T/dt 0  Z    ]

with the pressures themselves as unknowns (the paper writes ``-p``); each
further solid adds its own three rows and columns. The multipliers share the
solid's vector Q1 dofs; ``N_s`` is the 0/1 diagonal of the nodes that carry
one and ``Z`` the identity on the others (their multiplier is zero), which
keeps every block on a dolfinx index map. In steady mode the ``-N_s^T/dt``
block is absent: the constraint is ``N_f^T v = 0``.

This module only builds matrices; :class:`fsi_dlm.engine.linear_system.BlockSystem`
owns the system (its flat numbering, fixed and coupling parts, factorisation).
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import dolfinx.fem.petsc
import dolfinx.la.petsc
from dolfinx import fem
from fsi_dlm.fem.coupling import COO

__all__ = [
    "assemble_block",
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
    """The MatNest of a square list of blocks (``None`` for zero blocks).

    Note:
        Collective.
    """
    A = PETSc.Mat().createNest(blocks, comm=comm)
    A.assemble()
    return A
