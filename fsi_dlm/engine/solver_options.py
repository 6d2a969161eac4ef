# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The linear-solver strategies as PETSc options, and the tools to apply them.

:data:`SOLVER_OPTIONS` holds the PETSc options (prefix ``fsi_dlm_``) of each
strategy of ``Parameters.solver`` (``lu``, ``reuse``, ``blr``), built from the
MUMPS options (:data:`MUMPS_OPTIONS`) and the Krylov ones
(:data:`KRYLOV_OPTIONS`); :func:`scoped_options` puts options in PETSc's global
database for one block only, and :func:`fresh_lu` factorises a matrix afresh
with the ``lu`` options. The strategies are applied by
:class:`fsi_dlm.engine.linear_system.BlockSystem`.
"""

import contextlib
import time
from collections.abc import Iterator

from mpi4py import MPI
from petsc4py import PETSc

__all__ = ["KRYLOV_OPTIONS", "MUMPS_OPTIONS", "SOLVER_OPTIONS", "fresh_lu", "scoped_options"]

#: The LU factorisation of every strategy (MUMPS). ICNTL(7) = 6: QAMD ordering. The default
#: (METIS here) spends most of a factorisation in the analysis on these 2D meshes; QAMD cut
#: the whole run by 20-30 % at F(200x200) and F(400x400) (benchmarks/README.md).
#: ICNTL(14) = 100: twice MUMPS' estimated work space; with the default 20 %,
#: F(90x90)/S(9x45) on 2 processes failed with INFOG(1) = -9.
MUMPS_OPTIONS = {
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
    "mat_mumps_icntl_7": 6,
    "mat_mumps_icntl_14": 100,
}
#: The Krylov solver of the strategies that reuse a factorisation (``reuse``, ``blr``).
KRYLOV_OPTIONS = {"ksp_type": "fgmres", "ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 60}

#: PETSc options (prefix ``fsi_dlm_``) of each linear-solver strategy (``Parameters.solver``).
SOLVER_OPTIONS: dict[str, dict[str, object]] = {
    # a fresh MUMPS LU factorisation for every solve
    "lu": {"ksp_type": "preonly", **MUMPS_OPTIONS},
    # an earlier LU factorisation preconditions FGMRES; refactorise when it stops helping
    "reuse": {**KRYLOV_OPTIONS, **MUMPS_OPTIONS},
    # as "reuse", with MUMPS block low-rank compression (less memory and time on big meshes)
    "blr": {**KRYLOV_OPTIONS, **MUMPS_OPTIONS, "mat_mumps_icntl_35": 1, "mat_mumps_cntl_7": 1e-6},
}


@contextlib.contextmanager
def scoped_options(prefix: str, options: dict[str, object]) -> Iterator[None]:
    """Put ``options`` (under ``prefix``) in PETSc's global database for the enclosed block.

    The database is process-wide: options left in it would leak into every
    later solver of the same process (a test suite, a study). Options the
    user already set (``PETSC_OPTIONS``, the command line) win and are kept.
    """
    db = PETSc.Options()
    added = []
    for key, value in options.items():
        name = prefix + key
        if not db.hasName(name):
            db[name] = value
            added.append(name)
    try:
        yield
    finally:
        for name in added:
            db.delValue(name)


def fresh_lu(A: PETSc.Mat, comm: MPI.Comm, prefix: str) -> tuple[PETSc.KSP, float]:
    """A new direct solver of ``A`` (the ``lu`` strategy's MUMPS options under ``prefix``).

    Returns:
        The factorised KSP (the caller destroys it) and this process's seconds for the
        factorisation (``setUp``, timed after a barrier).

    Note:
        Collective.
    """
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
        ksp.setFromOptions()
        ksp.setOperators(A)
        comm.Barrier()
        t0 = time.perf_counter()
        ksp.setUp()
        seconds = time.perf_counter() - t0
    return ksp, seconds
