# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What a problem declares: its parameters, fluid domain, boundary conditions and solids.

:mod:`~fsi_dlm.spec.problem` defines :class:`~fsi_dlm.spec.problem.Param`, the
boundary conditions (:class:`~fsi_dlm.spec.problem.NoSlip`, ``Velocity``,
``Traction``, ``Pressure``, ``Free``, ``Periodic``, ``Paired``),
:class:`~fsi_dlm.spec.problem.Fluid`, :class:`~fsi_dlm.spec.problem.Solid` and
:class:`~fsi_dlm.spec.problem.Setup`, the data the engine reads. Problem files
import them through :mod:`fsi_dlm.problems`.

May import: geometry, forms and the ground modules; nothing above.
"""
