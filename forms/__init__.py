# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Pure UFL forms of the DLM/FD problems (installed as ``fsi_dlm.forms``).

Nothing here calls ``dolfinx.fem.form``, PETSc or MPI: each function takes
function spaces, coefficients and measures and returns ``ufl.Form`` objects.
The distributed-multiplier coupling (the N_f, N_s, I and P blocks of eq. (29))
is not a UFL form: it lives in :mod:`fsi_dlm.fem.coupling`.
"""

from fsi_dlm.forms.fluid import body_load, inlet_traction, shear_rate, stokes_blocks, traction_load
from fsi_dlm.forms.solid import (
    NEO_HOOKEAN_DEGREE,
    elasticity_blocks,
    fluid_stress_on_solid,
    neo_hookean_residual,
    prestress,
    strain,
    strain_components,
)

__all__ = [
    "NEO_HOOKEAN_DEGREE",
    "body_load",
    "elasticity_blocks",
    "fluid_stress_on_solid",
    "inlet_traction",
    "neo_hookean_residual",
    "prestress",
    "shear_rate",
    "stokes_blocks",
    "strain",
    "strain_components",
    "traction_load",
]
