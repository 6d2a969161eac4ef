# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The DLM/FD engine: the block system, its solution, and the time loops.

:mod:`~fsi_dlm.engine.solver` (:class:`~fsi_dlm.engine.solver.DLMSolver`: set-up
from a :class:`fsi_dlm.spec.problem.Setup`), with its parts
:mod:`~fsi_dlm.engine.step_system` (the blocks, coupling and right-hand side
of a step) and :mod:`~fsi_dlm.engine.newton` (one solve: Newton for
neo-Hookean solids, over the Krylov or the Schur path);
:mod:`~fsi_dlm.engine.loops` (pseudo-time, steady passes, physical time),
:mod:`~fsi_dlm.engine.linear_system` (the monolithic matrix and its MUMPS
factorisation / Krylov reuse), :mod:`~fsi_dlm.engine.solver_options` (the
linear-solver strategies' PETSc options), :mod:`~fsi_dlm.engine.schur` (the
Schur complement on the solids' unknowns) and :mod:`~fsi_dlm.engine.green`
(its columns of the fluid's inverse), :mod:`~fsi_dlm.engine.flat` (the flat
numbering) and :mod:`~fsi_dlm.engine.result`.

May import: physics, fem, spec, geometry, forms and the ground modules; nothing above.
"""
