# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Parameter studies and the exact theories they compare with.

One module per study: :mod:`~fsi_dlm.studies.paper` (the paper's Figs. 2-9),
:mod:`~fsi_dlm.studies.convergence` (DLM/FD against the body-fitted solution
under refinement), :mod:`~fsi_dlm.studies.particle` (free particles in shear
and elongation), :mod:`~fsi_dlm.studies.suspension` (suspensions in sliding
frames), :mod:`~fsi_dlm.studies.viscoelastic` (Oldroyd-B against Wi), and
:mod:`~fsi_dlm.studies.elastic_disk_theory` (the exact neo-Hookean disk).

May import: reference, simulation and everything below them; not cli.
"""
