# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The two non-matching rectangle meshes: the channel (fluid) and the bar (solid)."""

from mpi4py import MPI

import numpy as np

from dolfinx import mesh as dmesh
from fsi_dlm.config import Parameters

__all__ = ["INLET", "OUTLET", "WALL", "create_fluid_mesh", "create_solid_mesh"]

#: Facet tags of the fluid mesh.
INLET, OUTLET, WALL = 1, 2, 3


def create_fluid_mesh(comm: MPI.Comm, params: Parameters) -> tuple[dmesh.Mesh, dmesh.MeshTags]:
    """Quadrilateral mesh of the whole channel ``[0, L] x [0, H]`` (fictitious domain).

    Args:
        comm: Communicator the mesh is distributed over.
        params: Run parameters (``fluid``, ``length``, ``height``).

    Returns:
        The mesh and its boundary facet tags (:data:`INLET`, :data:`OUTLET`, :data:`WALL`).

    Note:
        Collective.
    """
    L, H = params.length, params.height
    msh = dmesh.create_rectangle(
        comm,
        [np.array([0.0, 0.0]), np.array([L, H])],
        list(params.fluid),
        dmesh.CellType.quadrilateral,
    )
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, fdim + 1)
    tol = 1e-10 * max(L, H)
    marked = []
    for tag, where in (
        (INLET, lambda x: np.isclose(x[0], 0.0, atol=tol)),
        (OUTLET, lambda x: np.isclose(x[0], L, atol=tol)),
        (WALL, lambda x: np.isclose(x[1], 0.0, atol=tol) | np.isclose(x[1], H, atol=tol)),
    ):
        facets = dmesh.locate_entities_boundary(msh, fdim, where)
        marked.append((facets, np.full(facets.size, tag, dtype=np.int32)))
    facets = np.concatenate([m[0] for m in marked])
    tags = np.concatenate([m[1] for m in marked])
    order = np.argsort(facets)
    # Corner facets cannot be both a wall and an inlet: facets are edges, and
    # each edge lies on exactly one side of the rectangle.
    ft = dmesh.meshtags(msh, fdim, facets[order], tags[order])
    return msh, ft


def create_solid_mesh(comm: MPI.Comm, params: Parameters) -> dmesh.Mesh:
    """Quadrilateral mesh of the undeformed bar ``[x_c - w/2, x_c + w/2] x [0, h_b]``.

    Args:
        comm: Communicator the mesh is distributed over.
        params: Run parameters (``solid`` and the bar geometry).

    Note:
        Collective.
    """
    (x0, y0), (x1, y1) = params.bar_box
    return dmesh.create_rectangle(
        comm,
        [np.array([x0, y0]), np.array([x1, y1])],
        list(params.solid),
        dmesh.CellType.quadrilateral,
    )
