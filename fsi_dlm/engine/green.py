# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Columns of the inverse of the fluid matrix ``F`` for the Schur path (its Green's function).

The Schur complement of :class:`fsi_dlm.engine.schur.FluidSchur` needs
``G = (F^-1)_DD`` on the fluid dofs ``D`` of the cells that hold points.
:class:`GreenColumns` (a part of ``FluidSchur``) computes such entries: by
MUMPS' computation of entries of the inverse (ICNTL(30), pruned solves,
called from PETSc's library: :meth:`GreenColumns._inverse_entries`; in
parallel from process 0's own factorisation of ``F``), or else by batched
solves with the factorisation (:meth:`GreenColumns._solved_columns`). It
also finds the dofs around the points (``HALO``) whose columns are worth
adding at once when a point enters a new cell.
"""

import ctypes
import logging

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

from dolfinx import geometry
from fsi_dlm.engine.solver_options import SOLVER_OPTIONS, scoped_options
from fsi_dlm.fem.coupling import _dof_indices

__all__ = ["BATCH", "HALO", "GreenColumns", "gather"]

#: The Schur path's log (its messages keep the name of :mod:`fsi_dlm.engine.schur`).
logger = logging.getLogger("fsi_dlm.engine.schur")

#: When the points reach dofs without columns, the columns of every dof of the cells whose
#: boxes, widened by this many cell sizes, hold a point are added (a particle turning in
#: place then needs no more).
HALO = 0.5
#: Columns of ``F^-1`` computed in one batched solve (memory: two dense blocks of this width).
BATCH = 128


def gather(comm: MPI.Comm, *arrays: np.ndarray) -> list[np.ndarray]:
    """Each array concatenated over all processes (the same on every process)."""
    if comm.size == 1:
        return list(arrays)
    return [np.concatenate(comm.allgather(a)) for a in arrays]


_INVERSE: list = []  # [the function, or None]: looked up once


def _get_inverse_function():
    """PETSc's ``MatMumpsGetInverseTranspose`` from the library this process loaded, or None."""
    if not _INVERSE:
        fn = None
        try:
            with open("/proc/self/maps") as maps:
                paths = {ln.split()[-1] for ln in maps if "libpetsc" in ln and ".so" in ln}
            for path in sorted(paths):
                lib = ctypes.CDLL(path)
                if hasattr(lib, "MatMumpsGetInverseTranspose"):
                    fn = lib.MatMumpsGetInverseTranspose
                    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
                    fn.restype = ctypes.c_int
                    break
        except OSError:
            fn = None
        _INVERSE.append(fn)
    return _INVERSE[0]


class GreenColumns:
    """Entries of ``F^-1``: the part of :class:`fsi_dlm.engine.schur.FluidSchur` that computes them.

    Uses the ``FluidSchur``'s fluid matrix ``F`` and its factorisation
    (``ksp``, options prefix ``prefix``), its communicator, timings and
    solver, its fluid numbering (``_fluid``) and its caches ``_seq`` (process
    0's copy of ``F`` and its factor) and ``_halo_tree``.
    """

    def _halo(self) -> np.ndarray:
        """Fluid indices of the velocity dofs of the cells within ``HALO`` cells of any point.

        Note:
            Collective.
        """
        sv = self.solver
        msh, tdim = sv.fluid_mesh, sv.fluid_mesh.topology.dim
        if self._halo_tree is None:
            n = msh.topology.index_map(tdim).size_local
            cells = np.arange(n, dtype=np.int32)
            h = float(np.max(msh.h(tdim, cells))) if n else 0.0
            h = self.comm.allreduce(h, op=MPI.MAX)
            self._halo_tree = geometry.bb_tree(msh, tdim, entities=cells, padding=HALO * h)
        pts = [s.multipliers.positions(s.moved(sv.params.geometry_update)) for s in sv.solids]
        pts = np.concatenate(pts)
        x = np.zeros((pts.shape[0], 3))
        x[:, : pts.shape[1]] = pts
        cells = np.unique(geometry.compute_collisions_points(self._halo_tree, x).array)
        dofs = _dof_indices(sv.V, sv.bcs_f, cells.astype(np.int32)).ravel()
        (out,) = gather(self.comm, self._fluid(0, np.unique(dofs[dofs >= 0])))
        return np.unique(out)

    def _solved_columns(self, allidx: np.ndarray, new: np.ndarray) -> np.ndarray:
        """``(F^-1)[allidx, new]`` by batched solves with the factorisation (collective)."""
        out = np.zeros((allidx.size, new.size))
        q = new.size
        r0, r1 = self.F.getOwnershipRange()
        mine = (allidx >= r0) & (allidx < r1)
        nloc = r1 - r0
        for j0 in range(0, q, BATCH):
            batch = new[j0 : j0 + BATCH]
            m = batch.size
            own = (batch >= r0) & (batch < r1)
            if self.comm.size == 1:  # a sparse right-hand side (MUMPS ICNTL(20)): faster
                Bt = PETSc.Mat().createAIJ((m, nloc), comm=PETSc.COMM_SELF)
                Bt.setPreallocationCOO(
                    np.arange(m, dtype=PETSc.IntType), batch.astype(PETSc.IntType)
                )
                Bt.setValuesCOO(np.ones(m), PETSc.InsertMode.INSERT_VALUES)
                Bt.assemble()
                B = PETSc.Mat().createTranspose(Bt)
                Bt.destroy()
            else:
                B = PETSc.Mat().createDense(((nloc, None), (None, m)), comm=self.comm)
                B.setUp()
                Ba = B.getDenseArray()
                Ba[:] = 0.0
                Ba[batch[own] - r0, np.flatnonzero(own)] = 1.0
                B.assemble()
            X = PETSc.Mat().createDense(((nloc, None), (None, m)), comm=self.comm)
            X.setUp()
            X.assemble()
            self.ksp.getPC().getFactorMatrix().matSolve(B, X)
            Xa = X.getDenseArray(readonly=True)
            rows_here = np.flatnonzero(mine)
            local = Xa[allidx[rows_here] - r0]
            rows, vals = gather(self.comm, rows_here, local)
            col = np.zeros((allidx.size, m))
            col[rows] = vals
            out[:, j0 : j0 + m] = col
            B.destroy()
            X.destroy()
        return out

    def _sequential_factor(self) -> PETSc.Mat | None:
        """The factor to take entries of ``F^-1`` from: the solver's, or in parallel a copy's.

        In parallel MUMPS' entries of the inverse left its instance unable to
        solve again (INFOG(1) = -22), so process 0 factorises a sequential
        copy of ``F`` for them, once (kept for the points' later cells).
        Returns None on the other processes.

        Note:
            Collective.
        """
        if self.comm.size == 1:
            return self.ksp.getPC().getFactorMatrix()
        if self._seq is None:
            root = self.comm.rank == 0
            n = self.F.getSize()[0] if root else 0
            rows = PETSc.IS().createGeneral(np.arange(n, dtype=PETSc.IntType), comm=PETSc.COMM_SELF)
            (sub,) = self.F.createSubMatrices(rows, rows)
            rows.destroy()
            ksp = None
            if root:
                ksp = PETSc.KSP().create(PETSc.COMM_SELF)
                prefix = self.prefix + "seq_"
                ksp.setOptionsPrefix(prefix)
                with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
                    ksp.setFromOptions()
                    ksp.setOperators(sub)
                    ksp.setUp()
            self._seq = (sub, ksp)
        _, ksp = self._seq
        return ksp.getPC().getFactorMatrix() if ksp is not None else None

    def _inverse_entries(self, allidx: np.ndarray, new: np.ndarray) -> np.ndarray | None:
        """``(F^-1)[allidx, new]`` by MUMPS' entries of the inverse (ICNTL(30)), or None.

        MUMPS computes requested entries of the inverse with the sparsity of
        both the right-hand sides and the requested solution exploited (a
        tenth of the cost of full solves here: 0.25 ms a column at F(128x64)
        against 4 ms). PETSc's ``MatMumpsGetInverseTranspose`` is not wrapped
        by petsc4py: called from PETSc's library, which this process has
        loaded; on process 0 (:meth:`_sequential_factor`), which shares the
        entries.

        Note:
            Collective.
        """
        fn = _get_inverse_function()
        if self.comm.allreduce(fn is None, op=MPI.LOR):
            return None
        with self.timings.phase("factorisation"):
            F = self._sequential_factor()
        out = None
        if F is not None:
            out = self._entries_from(fn, F, allidx, new)
        if self.comm.size > 1:
            if not self.comm.bcast(out is not None, root=0):
                return None
            if out is None:
                out = np.empty((allidx.size, new.size))
            self.comm.Bcast(out, root=0)  # the buffer, not a pickle (80 MB here)
        return out

    def _entries_from(self, fn, F: PETSc.Mat, allidx: np.ndarray, new: np.ndarray):
        """The entries by ``fn`` (``MatMumpsGetInverseTranspose``) from a sequential factor."""
        n = F.getSize()[0]
        counts = np.zeros(n, dtype=PETSc.IntType)
        counts[new] = allidx.size
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(PETSc.IntType)
        indices = np.tile(allidx, new.size).astype(PETSc.IntType)
        Bt = PETSc.Mat().createAIJ(
            (n, n), csr=(indptr, indices, np.zeros(indices.size)), comm=PETSc.COMM_SELF
        )
        Bt.assemble()
        del indices
        saved = {i: F.getMumpsIcntl(i) for i in (20, 30)}
        err = fn(ctypes.c_void_p(F.handle), ctypes.c_void_p(Bt.handle))
        for i, v in saved.items():  # back to ordinary solves
            F.setMumpsIcntl(i, v)
        if err != 0:
            Bt.destroy()
            logger.debug("MatMumpsGetInverseTranspose failed (%d): batched solves", err)
            return None
        _, aj, av = Bt.getValuesCSR()
        Bt.destroy()
        if aj.size != new.size * allidx.size:
            return None
        return np.ascontiguousarray(av.reshape(new.size, allidx.size).T)  # CSR columns sorted
