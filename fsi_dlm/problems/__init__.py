# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Problems: the one public place a problem file imports from, the built-ins, run parameters.

A *problem* is a Python module that defines ``NAME``, ``DESCRIPTION``,
``PARAMETERS`` and ``build(p, comm) -> Setup`` (see :mod:`fsi_dlm.spec.problem`
and ``docs/problems.md``). Everything it needs comes from here::

    from fsi_dlm.problems import Boundary, Free, NoSlip, Param, Pressure, Setup
    from fsi_dlm.problems import rectangle_fluid, side, solid, shapes

This package holds the built-in problems (``channel_bar``, ``shear_particle``,
``elongation_particle``, ``confined_cylinder``, ``periodic_channel``,
``shear_frame``), :mod:`~fsi_dlm.problems.loader` (a problem by name or path,
the ``problems`` command) and :mod:`~fsi_dlm.problems.parameters`
(:class:`Parameters`: the engine's options and a problem's values, TOML files).
The declarations themselves are defined lower down, in :mod:`fsi_dlm.spec`
(what a problem declares) and :mod:`fsi_dlm.geometry` (markers, shapes), so that
the engine can read them; this package only gathers them.

May import: engine, io, diagnostics and everything below; not simulation,
reference, studies or cli.
"""

from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry import shapes
from fsi_dlm.geometry.meshes import Marker, parse_mesh, side, tag_boundaries
from fsi_dlm.geometry.msh_file import MshFile
from fsi_dlm.geometry.shape import Shape
from fsi_dlm.geometry.shapes import Disk, Ellipse, HalfDisk, Rectangle
from fsi_dlm.physics.polymer import parameters as fluid_model_parameters
from fsi_dlm.problems.loader import BUILTIN, describe, load, plain, resolve
from fsi_dlm.problems.parameters import Parameters, load_toml
from fsi_dlm.spec.conditions import (
    Boundary,
    Free,
    NoSlip,
    Paired,
    Periodic,
    Pressure,
    Traction,
    Velocity,
)
from fsi_dlm.spec.params import Param, check_value
from fsi_dlm.spec.problem import SETS, Fluid, Setup, Solid, msh_fluid, rectangle_fluid, solid

__all__ = [
    "BUILTIN",
    "SETS",
    "Boundary",
    "ConfigError",
    "Disk",
    "Ellipse",
    "Fluid",
    "Free",
    "HalfDisk",
    "Marker",
    "MshFile",
    "NoSlip",
    "Paired",
    "Param",
    "Parameters",
    "Periodic",
    "Pressure",
    "Rectangle",
    "Setup",
    "Shape",
    "Solid",
    "Traction",
    "Velocity",
    "check_value",
    "describe",
    "fluid_model_parameters",
    "load",
    "load_toml",
    "msh_fluid",
    "parse_mesh",
    "plain",
    "rectangle_fluid",
    "resolve",
    "shapes",
    "side",
    "solid",
    "tag_boundaries",
]
