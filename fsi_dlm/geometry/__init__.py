# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Meshes and shapes: rectangles, gmsh shapes, ``.msh`` files, reference cells, checks.

:mod:`~fsi_dlm.geometry.meshes` (``NXxNY`` sizes, boundary markers, facet
tags), :mod:`~fsi_dlm.geometry.shapes` (solid shapes that mesh themselves with
gmsh), :mod:`~fsi_dlm.geometry.refcell` (the multilinear map of quadrilaterals
and hexahedra), :mod:`~fsi_dlm.geometry.checks` (sizes, memory and solids
inside the fluid, before anything is computed).

May import: the ground modules (errors, timing); nothing above.
"""
