# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The DLM/FD engine: the block system, its solution, and the time loops.

:mod:`~fsi_dlm.engine.solver` (:class:`~fsi_dlm.engine.solver.DLMSolver`: set-up
from a :class:`fsi_dlm.spec.problem.Setup`, one step, Newton for neo-Hookean
solids), :mod:`~fsi_dlm.engine.loops` (pseudo-time, steady passes, physical
time), :mod:`~fsi_dlm.engine.linear_system` (the monolithic matrix and its
MUMPS factorisation / Krylov reuse), :mod:`~fsi_dlm.engine.schur` (the Schur
complement on the solids' unknowns), :mod:`~fsi_dlm.engine.flat` (the flat
numbering) and :mod:`~fsi_dlm.engine.result`.

May import: physics, fem, spec, geometry, forms and the ground modules; nothing above.
"""
