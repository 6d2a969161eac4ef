# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What a solid shape is and gives: the interface ``Shape`` and the ``SolidMesh`` it meshes into.

:meth:`Shape.mesh` gives the undeformed solid mesh of the DLM/FD engine, a
:class:`SolidMesh` (the mesh, its facet tags, its named boundary parts);
:meth:`Shape.occ` adds the same geometry to the current gmsh OpenCASCADE model,
for the body-fitted reference; :meth:`Shape.contains`, :meth:`Shape.bounds` and
:meth:`Shape.area` describe the geometric shape. The shapes themselves are in
:mod:`fsi_dlm.geometry.shapes` and :mod:`fsi_dlm.geometry.msh_file`.
"""

import dataclasses

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh

__all__ = ["Bools", "Box", "Points", "Shape", "SolidMesh"]

Points, Bools = npt.NDArray[np.float64], npt.NDArray[np.bool_]
Box = tuple[tuple[float, float], tuple[float, float]]


@dataclasses.dataclass
class SolidMesh:
    """A solid's mesh.

    Attributes:
        mesh: Degree-1 quadrilateral mesh, geometric dimension 2.
        facet_tags: Boundary facets tagged by part.
        parts: Part name -> tag in ``facet_tags``.
    """

    mesh: dmesh.Mesh
    facet_tags: dmesh.MeshTags
    parts: dict[str, int]


class Shape:
    """A solid shape (the base class); ``name`` is the solid's name."""

    name, kind = "solid", "shape"

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """The quadrilateral mesh with its boundary parts (collective)."""
        raise NotImplementedError

    def occ(self) -> int:
        """Adds the surface to the current ``gmsh.model.occ`` (no synchronize); its tag."""
        raise NotImplementedError

    def contains(self, x: Points) -> Bools:
        """Whether the points ``x`` (shape ``(n, 2)``) lie in the closed shape."""
        raise NotImplementedError

    def bounds(self) -> Box:
        """The bounding box ``((xmin, ymin), (xmax, ymax))``."""
        raise NotImplementedError

    def area(self) -> float:
        """The exact area of the geometric shape."""
        raise NotImplementedError

    @property
    def _label(self) -> str:
        return f"{self.kind} {self.name!r}"

    def _tol(self) -> float:
        (x0, y0), (x1, y1) = self.bounds()
        return 1e-10 * max(x1 - x0, y1 - y0)
