# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What a problem declares: its parameters, fluid domain, boundary conditions and solids.

:mod:`~fsi_dlm.spec.params` defines :class:`~fsi_dlm.spec.params.Param` (a
problem's parameter, its kinds and :func:`~fsi_dlm.spec.params.check_value`);
:mod:`~fsi_dlm.spec.conditions` the boundary conditions
(:class:`~fsi_dlm.spec.conditions.NoSlip`, ``Velocity``, ``Traction``,
``Pressure``, ``Free``, ``Periodic``, ``Paired``) and
:class:`~fsi_dlm.spec.conditions.Boundary`; :mod:`~fsi_dlm.spec.problem`
:class:`~fsi_dlm.spec.problem.Fluid`, :class:`~fsi_dlm.spec.problem.Solid` and
:class:`~fsi_dlm.spec.problem.Setup`, the data the engine reads, and the
helpers that build them. Problem files import them through :mod:`fsi_dlm.problems`.

May import: geometry, forms and the ground modules; nothing above.
"""
