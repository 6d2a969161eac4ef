# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Mesh sizes from the command line, boundary markers, and facet tags of boundary parts."""

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError

__all__ = ["Marker", "parse_mesh", "side", "tag_boundaries"]


def parse_mesh(text: str, name: str = "mesh") -> tuple[int, int]:
    """Parse ``"NXxNY"`` into two positive integers.

    Args:
        text: The mesh string, e.g. ``"50x50"``.
        name: The option name, for the error message.

    Returns:
        ``(nx, ny)``.

    Raises:
        ConfigError: If the string is not two positive integers joined by ``x``.
    """
    if isinstance(text, (tuple, list)) and len(text) == 2:
        parts = [str(t) for t in text]
    else:
        parts = str(text).lower().split("x")
    ok = len(parts) == 2 and all(p.strip().isdigit() for p in parts)
    if ok:
        nx, ny = (int(p) for p in parts)
        ok = nx > 0 and ny > 0
    if not ok:
        raise ConfigError(
            f"{name} = {text!r}: expected two positive integers as NXxNY, e.g. '50x50'"
        )
    return nx, ny


Marker = Callable[[npt.NDArray[np.float64]], npt.NDArray[np.bool_]]


def tag_boundaries(msh: dmesh.Mesh, parts: Sequence[tuple[int, Marker]]) -> dmesh.MeshTags:
    """Facet tags of boundary parts given by markers (the first matching part wins).

    Args:
        msh: The mesh.
        parts: ``(tag, marker)`` in order of priority.

    Note:
        Collective.
    """
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, fdim + 1)
    taken = np.zeros(
        msh.topology.index_map(fdim).size_local + msh.topology.index_map(fdim).num_ghosts,
        dtype=np.int32,
    )
    for tag, marker in parts:
        facets = dmesh.locate_entities_boundary(msh, fdim, marker)
        facets = facets[taken[facets] == 0]
        taken[facets] = tag
    facets = np.flatnonzero(taken).astype(np.int32)
    return dmesh.meshtags(msh, fdim, facets, taken[facets])


def side(axis: int, value: float, scale: float = 1.0) -> Marker:
    """A marker of the points with ``x[axis] = value`` (to a relative 1e-10 of ``scale``)."""
    tol = 1e-10 * max(abs(scale), 1.0)
    return lambda x: np.isclose(x[axis], value, atol=tol)
