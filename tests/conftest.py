import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
#
# pytest set-up shared by all tests (the dolfinx v0.11 python/test pattern):
#
# * ``@pytest.mark.skip_in_parallel`` tests are skipped when run on more than
#   one MPI rank (``mpirun -n 2 python -m mpi4py -m pytest ...``).
# * After every test, garbage is collected and all ranks meet at a barrier, so
#   that collective destructors (PETSc objects, meshes) run in the same order
#   on every rank.
# * ``tempdir`` is one directory shared by all ranks (rank 0's ``tmp_path``).

import gc
from pathlib import Path

import pytest
from mpi4py import MPI

import dolfinx.mesh
from fsi_dlm.petsc_garbage import cleanup


def pytest_collection_finish(session):
    """Move everything imported so far (modules, classes, forms' code) out of the collector's way.

    The fixture below collects garbage after every test; with the objects of dolfinx, UFL,
    PETSc and the test modules frozen (``gc.freeze``, never freed anyway) each collection
    scans only what the tests created: 29 ms a collection before, a third of the run time
    of some files.
    """
    gc.collect()
    gc.freeze()


def pytest_runtest_setup(item):
    """Skip ``skip_in_parallel`` tests on more than one rank."""
    if item.get_closest_marker("skip_in_parallel") and MPI.COMM_WORLD.size > 1:
        pytest.skip("This test should only be run in serial")


@pytest.fixture(autouse=True)
def gc_barrier(monkeypatch):
    """Collect garbage, free PETSc's parked objects and synchronise all ranks after each test.

    Every mesh a test builds is kept alive to the end of the test, so that the
    parallel PETSc objects petsc4py parks on its communicator can be destroyed
    then (:mod:`fsi_dlm.petsc_garbage`): without this the suite runs out of MPI
    communicators on 2 ranks.
    """
    meshes = []
    init = dolfinx.mesh.Mesh.__init__

    def tracked(self, *args, **kwargs):
        init(self, *args, **kwargs)
        meshes.append(self)

    monkeypatch.setattr(dolfinx.mesh.Mesh, "__init__", tracked)
    yield
    monkeypatch.undo()
    cleanup(meshes)
    meshes.clear()
    gc.collect()
    MPI.COMM_WORLD.Barrier()


@pytest.fixture
def tempdir(tmp_path) -> Path:
    """A temporary directory, the same path on every rank (rank 0's ``tmp_path``)."""
    comm = MPI.COMM_WORLD
    path = Path(comm.bcast(str(tmp_path), root=0))
    if comm.rank == 0:
        path.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    return path
