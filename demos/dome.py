# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""An elastic dome (a half-disk) pinned on the bottom wall of the channel, meshed with gmsh.

Run it with::

    python -m fsi_dlm run --problem demos/dome.py --output results/dome

The half-disk of radius 0.2 stands on the bottom wall at ``x = 0.5``; its
flat side (the gmsh part ``base``) is pinned. The solid mesh is made by gmsh
(quadrilaterals by recombination, nodes on the exact arc) through
:class:`fsi_dlm.geometry.shapes.HalfDisk`; the fluid is the paper's channel.
"""

import numpy as np

from fsi_dlm.problems import (
    Boundary,
    Free,
    HalfDisk,
    NoSlip,
    Param,
    Pressure,
    Setup,
    rectangle_fluid,
    solid,
)

NAME = "dome"
DESCRIPTION = "an elastic half-disk pinned on the bottom wall of the channel (gmsh mesh)"

PARAMETERS = [
    Param("fluid", "50x50", "fluid mesh NXxNY", kind="mesh"),
    Param("solid_h", 0.04, "solid mesh size (gmsh; at least about twice the fluid cell size)"),
    Param("radius", 0.2, "radius of the dome"),
    Param("center", 0.5, "x of the dome's centre on the bottom wall", kind="float"),
    Param("dp", 1.0, "pressure drop from inlet to outlet"),
    Param("E", 1.0e4, "Young's modulus (nu = 0.5, mu = E/3)"),
    Param("eta", 1.0, "fluid viscosity"),
]


def build(p, comm) -> Setup:
    """The channel and the dome."""
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (1.0, 1.0)),
        p.fluid,
        [
            Boundary("inlet", Pressure(p.dp), lambda x: np.isclose(x[0], 0.0)),
            Boundary("outlet", Free(), lambda x: np.isclose(x[0], 1.0)),
            Boundary("wall", NoSlip(), lambda x: np.isclose(x[1], 0.0) | np.isclose(x[1], 1.0)),
        ],
        eta=p.eta,
    )
    shape = HalfDisk((p.center, 0.0), p.radius, p.solid_h, name="dome")  # parts "base", "arc"
    # pinned on its flat side; the profile is the vertical line through its top
    dome = solid(comm, shape, p.E / 3.0, p.set, pinned="base", profile=(0, p.center))
    return Setup(fluid, [dome])
