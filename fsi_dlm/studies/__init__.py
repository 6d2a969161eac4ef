# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Parameter studies and the exact theories they compare with.

The ``study`` command is :mod:`~fsi_dlm.studies.command`; each study has a
module that runs it and modules for its parts (``_cases``: what runs,
``_analysis``/``_record``: the numbers, ``_figures``, ``_tables``):

- :mod:`~fsi_dlm.studies.paper` (the paper's Figs. 2-9), with
  ``paper_cases``, ``paper_flow`` (the shear-rate jump), ``paper_record``,
  ``paper_tables`` and ``paper_figures``;
- :mod:`~fsi_dlm.studies.convergence` (DLM/FD against the body-fitted
  solution under refinement), with ``convergence_errors``,
  ``convergence_reference`` and ``convergence_outputs``;
- :mod:`~fsi_dlm.studies.particle` (free particles in shear and elongation),
  with ``particle_cases``, ``particle_analysis`` and ``particle_figures``;
- :mod:`~fsi_dlm.studies.suspension` (suspensions in sliding frames), with
  ``suspension_cases``, ``suspension_analysis`` and ``suspension_figures``;
- :mod:`~fsi_dlm.studies.viscoelastic` (Oldroyd-B against Wi);
- :mod:`~fsi_dlm.studies.runner`: running a case or a body-fitted reference
  and the command front, shared by ``particle``, ``suspension`` and
  ``viscoelastic``;
- :mod:`~fsi_dlm.studies.elastic_disk_theory` (the exact neo-Hookean disk).

May import: reference, simulation and everything below them; not cli.
"""

__all__: list[str] = []
