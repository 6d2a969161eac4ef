# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The physical models as they enter the engine: the fluid and the solids.

:mod:`~fsi_dlm.physics.fluid` (Stokes: spaces, boundary conditions, blocks),
:mod:`~fsi_dlm.physics.periodic_fluid` (its periodic and sliding parts),
:mod:`~fsi_dlm.physics.solid` (Hookean solids and their coupling points),
:mod:`~fsi_dlm.physics.hyperelastic` (the incompressible neo-Hookean solid),
:mod:`~fsi_dlm.physics.polymer` and :mod:`~fsi_dlm.physics.conformation`
(Oldroyd-B), :mod:`~fsi_dlm.physics.suspension` (placement and repulsion of
particles in a frame). The weak forms themselves are pure UFL in :mod:`fsi_dlm.forms`.

May import: fem, spec, geometry, forms and the ground modules; nothing above.
"""
