# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Meshing a solid with gmsh on rank 0: a fresh model, the quadrilateral check, the distribution.

gmsh runs on rank 0 only, in a fresh model removed afterwards (initialised and
finalised here unless the caller runs it; options restored: :func:`gmsh_model`).
:func:`mesh_on_root` fills the model there and distributes the mesh with
``dolfinx.io.gmsh.model_to_mesh`` as a :class:`~fsi_dlm.geometry.shape.SolidMesh`;
an error on rank 0 is raised on every rank. :func:`check_quads` refuses any cell
but the 4-node quadrilateral (the engine's solid cells).
"""

import contextlib
import itertools
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from mpi4py import MPI

import gmsh
import numpy as np

from dolfinx import mesh as dmesh
from dolfinx.io.gmsh import model_to_mesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.shape import SolidMesh

__all__ = ["QUAD", "QUAD_OPTIONS", "check_quads", "gmsh_model", "mesh_on_root"]

QUAD = 3  # gmsh's element type of the 4-node quadrilateral
#: gmsh options of the all-quadrilateral meshes (see :mod:`fsi_dlm.geometry.shapes`).
QUAD_OPTIONS = {"Mesh.Algorithm": 6, "Mesh.RecombineAll": 1, "Mesh.RecombinationAlgorithm": 2}
QUAD_OPTIONS |= {"Mesh.ElementOrder": 1, "Mesh.SubdivisionAlgorithm": 0, "Mesh.MeshSizeFactor": 1}
_ids = itertools.count()


@contextlib.contextmanager
def gmsh_model(label: str, options: dict[str, float] | None = None) -> Iterator[Any]:
    """A fresh current gmsh model (removed afterwards), with ``options`` set meanwhile.

    Yields the ``gmsh`` module. Named ``fsi_dlm-<label>-<n>``; gmsh is initialised
    here (and finalised afterwards) unless the caller runs it already.
    """
    if own := not gmsh.isInitialized():
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    options = {"General.Terminal": 0, **(options or {})}
    saved = {k: gmsh.option.getNumber(k) for k in options}
    previous, name = gmsh.model.getCurrent(), f"fsi_dlm-{label}-{next(_ids)}"
    try:
        for k, v in options.items():
            gmsh.option.setNumber(k, v)
        gmsh.model.add(name)
        yield gmsh
    finally:
        if name in gmsh.model.list():
            gmsh.model.setCurrent(name)
            gmsh.model.remove()
        with contextlib.suppress(Exception):
            gmsh.model.setCurrent(previous)
        for k, v in saved.items():
            gmsh.option.setNumber(k, v)
        if own:
            gmsh.finalize()


def check_quads(label: str, surfaces: Sequence[int] = (-1,)) -> None:
    """Refuses any 2D element of the ``surfaces`` but the 4-node quadrilateral."""
    m = gmsh.model.mesh
    cells = [(t, len(e)) for s in surfaces for t, e in zip(*m.getElements(2, s)[:2], strict=True)]
    if bad := ", ".join(f"{n} {m.getElementProperties(t)[0]!r}" for t, n in cells if t != QUAD):
        raise ConfigError(f"{label}: cells must be 4-node quadrilaterals, found {bad}")


def mesh_on_root(comm: MPI.Comm, label: str, build: Callable, options=None) -> SolidMesh:
    """``build()`` fills a fresh model on rank 0; the mesh is distributed from there."""
    with gmsh_model(label, options) if comm.rank == 0 else contextlib.nullcontext():
        error = None
        if comm.rank == 0:
            try:
                build()
                gmsh.model.mesh.renumberNodes()  # model_to_mesh needs the nodes 1..N
            except ConfigError as e:
                error = (ConfigError, str(e))
            except Exception as e:  # every rank must learn of it
                error = (RuntimeError, f"{label}: gmsh failed: {' '.join(str(e).split())}")
        error = comm.bcast(error, root=0)
        if error is not None:
            raise error[0](error[1])
        data = model_to_mesh(gmsh.model, comm, 0, gdim=2)
    tags, none = data.facet_tags, np.zeros(0, dtype=np.int32)  # None: no physical curves
    tags = dmesh.meshtags(data.mesh, 1, none, none) if tags is None else tags
    parts = {n: int(t) for n, (d, t) in data.physical_groups.items() if d == 1 and n}
    return SolidMesh(data.mesh, tags, parts)
