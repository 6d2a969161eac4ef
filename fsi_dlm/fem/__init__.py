# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Finite-element building blocks of the DLM/FD method.

:mod:`~fsi_dlm.fem.coupling` (point location on the fluid mesh, the coupling
matrices N_f, the collocation and fluid-stress blocks), :mod:`~fsi_dlm.fem.assembly`
(blocks from UFL forms, AIJ matrices from triplets), :mod:`~fsi_dlm.fem.periodic`
(periodic and sliding constraints as a prolongation P) with
:mod:`~fsi_dlm.fem.pairing` (a pair of sides, its trace basis, the jump across it),
:mod:`~fsi_dlm.fem.sliding` (the mortar pairing of a sliding pair, its cheap
re-reduction) and :mod:`~fsi_dlm.fem.prolongation` (reductions and expansions
through P).

May import: spec, geometry, forms and the ground modules; nothing above.
"""
