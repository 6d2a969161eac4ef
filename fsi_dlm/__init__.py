# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""DLM/FD fictitious-domain simulation of elastic solids in Stokes flow.

Implements Myung, Hwang, Won, Ahn and Lee, "Finite element analysis of
elastic solid/Stokes flow interaction problem", Korea-Australia Rheology
Journal 19(4), 2007, on FEniCSx (dolfinx 0.11).

Importing this package first imports ``dolfinx_solver`` when it is
installed (the PyPI wheel stack); that module must be loaded before
``dolfinx`` and ``petsc4py``. Any other dolfinx 0.11 install works without it.
"""

try:  # the wheel stack must be initialised before dolfinx/petsc4py
    import dolfinx_solver  # noqa: F401
except ImportError:  # official image or another dolfinx 0.11 install
    pass

from fsi_dlm.errors import ConfigError

__version__ = "0.1.0"

__all__ = ["ConfigError", "__version__"]
