# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A slender elastic flap pinned on the floor of a lid-driven cavity: a problem file.

Run it with::

    python -m fsi_dlm run --problem demos/flap_in_cavity.py --output results/flap
    python -m fsi_dlm run --problem demos/flap_in_cavity.py --steady --output results/flap_steady
    python -m fsi_dlm reference --problem demos/flap_in_cavity.py --output results/flap_ref

The unit cavity ``[0, 1] x [0, 1]`` has its lid ``y = 1`` moving at ``(--lid, 0)``
and no-slip on the three other walls (a closed box: the pressure has zero
mean). The flap ``[0.475, 0.525] x [0, 0.5]`` (``--flap-width``, ``--flap-height``)
is pinned on the floor. It is four times thinner than the paper's bar and so
64 times softer in bending: the paper's pseudo-time step (``dt = 1e-3``)
contracts its increments by only 0.3 % a step, and the loop grows the step
while they keep falling slowly (:mod:`fsi_dlm.engine.loops`), so that the
default run converges to the steady state that ``--steady`` reaches directly.
"""

from fsi_dlm.problems import (
    Boundary,
    NoSlip,
    Param,
    Rectangle,
    Setup,
    Velocity,
    rectangle_fluid,
    side,
    solid,
)

NAME = "flap-in-cavity"
DESCRIPTION = "a slender elastic flap pinned on the floor of a lid-driven cavity"

PARAMETERS = [
    Param("fluid", "40x40", "fluid mesh NXxNY", kind="mesh"),
    Param("solid", "2x20", "flap mesh MXxMY", kind="mesh"),
    Param("lid", 1.0, "lid speed (x direction)", kind="float"),
    Param("E", 1.0e5, "Young's modulus of the flap (nu = 0.5, mu = E/3)"),
    Param("eta", 1.0, "fluid viscosity"),
    Param("flap_width", 0.05, "flap width"),
    Param("flap_height", 0.5, "flap height"),
]


def build(p, comm) -> Setup:
    """The cavity and the flap."""
    floor, lid = side(1, 0.0), side(1, 1.0)
    left, right = side(0, 0.0), side(0, 1.0)
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (1.0, 1.0)),
        p.fluid,
        [
            Boundary("lid", Velocity((p.lid, 0.0)), lid),
            Boundary("walls", NoSlip(), lambda x: floor(x) | left(x) | right(x)),
        ],
        eta=p.eta,
    )
    x0 = 0.5 - p.flap_width / 2
    shape = Rectangle(((x0, 0.0), (x0 + p.flap_width, p.flap_height)), p.solid, name="flap")
    return Setup(fluid, [solid(comm, shape, p.E / 3.0, p.set, pinned="base", profile=(0, x0))])
