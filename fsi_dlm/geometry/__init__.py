# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Meshes and shapes: rectangles, gmsh shapes, ``.msh`` files, reference cells, checks.

:mod:`~fsi_dlm.geometry.meshes` (``NXxNY`` sizes, boundary markers, facet
tags), :mod:`~fsi_dlm.geometry.shapes` (solid shapes that mesh themselves, most
with gmsh: rectangles, disks, ellipses, half-disks), :mod:`~fsi_dlm.geometry.msh_file`
(a solid read from a ``.msh`` file), :mod:`~fsi_dlm.geometry.shape` (what every
shape implements, and the :class:`~fsi_dlm.geometry.shape.SolidMesh` it gives),
:mod:`~fsi_dlm.geometry.gmsh_mesh` (gmsh on rank 0, the mesh distributed),
:mod:`~fsi_dlm.geometry.refcell` (the multilinear map of quadrilaterals
and hexahedra), :mod:`~fsi_dlm.geometry.checks` (sizes, memory and solids
inside the fluid, before anything is computed).

May import: the ground modules (errors, timing); nothing above.
"""
