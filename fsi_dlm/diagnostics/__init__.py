# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Quantities computed from a solved state: particles, bulk stress, forces and side profiles.

:mod:`~fsi_dlm.diagnostics.particles` (centroid, area, orientation, Taylor
deformation of a free solid), :mod:`~fsi_dlm.diagnostics.bulk` (effective
viscosity of a sliding frame), :mod:`~fsi_dlm.diagnostics.profiles` (the
bar's left side of Figs. 2-8, forces on solids).

May import: engine, physics and everything below; not io (independent), problems or above.
"""
