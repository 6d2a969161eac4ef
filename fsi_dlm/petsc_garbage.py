# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Destroy the parallel PETSc objects that petsc4py parks instead of freeing.

Destroying a parallel PETSc object is collective, and Python's garbage
collector frees objects at moments that differ from rank to rank; so petsc4py
does not destroy such an object when Python frees it, but parks it in a
garbage list of the object's communicator until ``PETSc.garbage_cleanup(comm)``
is called on every rank of that communicator. Every dolfinx mesh has its own
duplicated communicator, and the matrices, vectors and solvers assembled on it
keep it alive: a process that builds many solvers (a study, the test suite)
piles up parked objects and their communicators until MPICH runs out of them
("Too many communicators", 2048 per process). This module frees them where the
program is at the same point on every rank.

A second leak keeps whole meshes alive: the ``functools.singledispatchmethod`` of
Python 3.13.0 (the venv's; 3.12.1 and 3.11.7 have no such cache) caches each
instance's bound method in a ``WeakKeyDictionary`` whose values refer back to their
keys, so the instances are never freed (later CPython releases dropped the cache,
as far as we know from 3.13.2). UFL's
``DAGTraverser`` (``ufl.derivative``, ``apply_derivatives``: every neo-Hookean
tangent and Oldroyd-B Jacobian) dispatches through it, and each traverser's
expression cache holds the form's coefficients, their function spaces and meshes,
and so the meshes' communicators: measured, 79 dead meshes alive at the end of the
test suite and the ``mpirun -n 2`` suite out of communicators. :func:`cleanup`
empties those caches (dropping only cached bound methods, rebuilt on demand).
"""

import functools
import gc
import sys
from collections.abc import Iterable

from mpi4py import MPI
from petsc4py import PETSc

__all__ = ["cleanup", "clear_dispatch_caches"]


def cleanup(meshes: Iterable) -> None:
    """Collect Python's garbage, then destroy the PETSc garbage on each mesh's communicator.

    Args:
        meshes: dolfinx meshes, still alive, in the same order on every rank
            (their communicators must be valid here).

    Note:
        Collective over each mesh's communicator and ``COMM_WORLD``.
    """
    clear_dispatch_caches()
    gc.collect()
    for m in meshes:
        PETSc.garbage_cleanup(m.comm)
    PETSc.garbage_cleanup(MPI.COMM_WORLD)


def clear_dispatch_caches() -> int:
    """Empty the per-instance caches of UFL's ``singledispatchmethod`` s (see the module note).

    Returns:
        The number of cached entries dropped (0 on a Python without the cache).
    """
    dropped = 0
    for name, module in list(sys.modules.items()):
        if not (name == "ufl" or name.startswith("ufl.")) or module is None:
            continue
        for cls in list(vars(module).values()):
            if not isinstance(cls, type) or cls.__module__ != name:
                continue
            for attr in vars(cls).values():
                cache = getattr(attr, "_method_cache", None)
                if isinstance(attr, functools.singledispatchmethod) and cache is not None:
                    dropped += len(cache)
                    cache.clear()
    return dropped
