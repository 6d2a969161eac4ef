# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference solutions and the comparison of a run with one.

Conforming gmsh meshes around the solids (:mod:`~fsi_dlm.reference.mesh`), the
paper's channel-bar reference (:mod:`~fsi_dlm.reference.channel_bar`, its steps
in :mod:`~fsi_dlm.reference.channel_bar_steps`), any problem with pinned solids
(:mod:`~fsi_dlm.reference.bodyfitted`), one free particle
(:mod:`~fsi_dlm.reference.particle`: the torque-free rotation;
:mod:`~fsi_dlm.reference.particle_deformation`: the static deformation), steady
Oldroyd-B flow (:mod:`~fsi_dlm.reference.viscoelastic`, on the meshes of
:mod:`~fsi_dlm.reference.channel_meshes`) and the confined cylinder's reference
(:mod:`~fsi_dlm.reference.cylinder`), what they share
(:mod:`~fsi_dlm.reference.common`), the results folder
(:mod:`~fsi_dlm.reference.results`), the commands
(:mod:`~fsi_dlm.reference.command`, :mod:`~fsi_dlm.reference.generic`), the
shipped reference profile (:mod:`~fsi_dlm.reference.base_profile`) and
``compare`` (:mod:`~fsi_dlm.reference.compare`).

May import: problems and everything below; not simulation (the two are independent), studies or cli.
"""
