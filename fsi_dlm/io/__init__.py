# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Input and output at the edge: atomic files, fields, pictures, streamlines, checkpoints.

:mod:`~fsi_dlm.io.files` (atomic JSON/TOML/CSV writes on rank 0),
:mod:`~fsi_dlm.io.fields` (XDMF/VTX/VTK fields of a solved state),
:mod:`~fsi_dlm.io.picture` and :mod:`~fsi_dlm.io.streamlines` (the PNG of a
run), :mod:`~fsi_dlm.io.checkpoint` (restartable state).

May import: engine, physics and everything below; not diagnostics (independent), problems or above.
"""
