# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Input and output at the edge: atomic files, fields, pictures, streamlines, checkpoints.

:mod:`~fsi_dlm.io.files` (atomic JSON/TOML/CSV writes on rank 0);
the fields of a solved state: :mod:`~fsi_dlm.io.fields` (:func:`~fsi_dlm.io.fields.write_fields`:
the XDMF/HDF5, VTK and VTX files), :mod:`~fsi_dlm.io.series` (their time
series), :mod:`~fsi_dlm.io.output_fields` (the output Functions they are
written from), :mod:`~fsi_dlm.io.xdmf` (XDMF/HDF5 writers),
:mod:`~fsi_dlm.io.paraview` (VTK files that ParaView opens as one dataset),
:mod:`~fsi_dlm.io.readback` (reading the HDF5 files back); the PNG of a run:
:mod:`~fsi_dlm.io.picture`, with :mod:`~fsi_dlm.io.drawing` and
:mod:`~fsi_dlm.io.streamlines`; :mod:`~fsi_dlm.io.checkpoint` (restartable
state).

May import: engine, physics and everything below; not diagnostics (independent), problems or above.
"""
