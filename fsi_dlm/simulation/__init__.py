# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""One DLM/FD simulation, from parameters to a results folder.

:func:`fsi_dlm.simulation.case.run_case` builds the problem, runs the engine,
checkpoints, writes the fields, pictures and ``summary.json``
(:mod:`fsi_dlm.simulation.summary`); :mod:`fsi_dlm.simulation.command` is the
``run`` command in front of it (its options, the parameters they resolve to,
the exit codes).

May import: problems and everything below; not reference (the two are independent), studies or cli.
"""
