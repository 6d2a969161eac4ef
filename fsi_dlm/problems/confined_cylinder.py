# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The Oldroyd-B confined-cylinder benchmark: a fixed cylinder midway in a channel.

A cylinder of radius ``R`` (``--radius``) at the origin, midway in the channel
``[-L_in, L_out] x [-2R, 2R]`` (half-width ``2R``: blockage 0.5; ``L_in`` and
``L_out`` are ``--inlet-length`` and ``--outlet-length`` radii), creeping flow,
the Poiseuille profile of mean velocity ``U`` (``--velocity``) at the inlet, no
slip on the walls and the cylinder. Oldroyd-B fluid of total viscosity ``eta``
(``--eta``), viscosity ratio ``beta = eta_s / eta`` (``--beta``, in (0, 1];
0.59 in the benchmark) and Weissenberg number ``Wi = lambda U / R`` (``--wi``,
at least 0). The drag factor is ``K = F_x / (eta U)``; at ``Wi = 0`` the flow
is Newtonian (Stokes) of viscosity ``eta``.

``python -m fsi_dlm reference --problem confined-cylinder [--wi W] [--beta B]
[--h H]`` solves it body-fitted (:func:`reference`): steady Oldroyd-B by
:class:`fsi_dlm.reference.viscoelastic.SteadyOldroydB` (DEVSS-G/SUPG, P2-P1-P1-P1,
Newton, continuation in Wi by steps of 0.1) on the gmsh mesh of the upper half
(:func:`fsi_dlm.reference.channel_meshes.confined_cylinder_mesh`, curved triangles, size
``H`` on the cylinder, default ``0.04 R``), and writes ``summary.json`` with
``drag_K``, ``drag_K_integral`` (the boundary integral of the stress, a check)
and ``continuation`` (K at every continuation step). Where Newton fails (step
below 1e-3), ``summary.json`` holds what was reached, ``converged`` is false
and the exit code is 3.

``python -m fsi_dlm run --problem confined-cylinder`` builds the DLM/FD setup
(:func:`build`): the full channel, the cylinder a stiff disk held fixed (every
multiplier node at rest), the fluid Oldroyd-B by default (``--fluid-model``; the
engine's staggered polymer stress, :mod:`fsi_dlm.physics.polymer`). Its ``drag_K`` on
the default mesh (``--fluid 320x32``, h = R/8) is within 0.2 % (D sets) and
1.4 % (B sets) of the body-fitted K at Wi = 0, within 1.3 % and 2 % at Wi = 0.6
(docs/viscoelastic-record.md, "DLM/FD confined cylinder: the drag").
"""

import dataclasses
import logging

import numpy as np

from fsi_dlm.physics import polymer
from fsi_dlm.problems import (
    SETS,
    Boundary,
    Free,
    NoSlip,
    Param,
    Setup,
    Velocity,
    rectangle_fluid,
    side,
    solid,
    tag_boundaries,
)

__all__ = [
    "DESCRIPTION",
    "NAME",
    "PARAMETERS",
    "build",
    "run_summary",
    "solid_h_default",
    "viscoelastic_scales",
]

NAME = "confined-cylinder"
DESCRIPTION = "Oldroyd-B benchmark: a fixed cylinder midway in a channel (blockage 0.5)"


PARAMETERS = [
    *polymer.parameters(model="oldroyd-b"),  # --fluid-model, --wi (L = R), --beta
    Param("eta", 1.0, "total viscosity eta_s + eta_p"),
    Param("velocity", 1.0, "mean inflow velocity U"),
    Param("radius", 1.0, "cylinder radius R (channel half-width 2R)"),
    Param("inlet_length", 20.0, "channel length upstream of the centre, in radii"),
    Param("outlet_length", 20.0, "channel length downstream of the centre, in radii"),
    Param("fluid", "320x32", "DLM/FD fluid mesh NXxNY of the whole channel", kind="mesh"),
    Param("solid_h", None, "DLM/FD cylinder mesh size (default 1.5 fluid cells, B sets 0.7)"),
    Param("E", 1.0e6, "DLM/FD: Young's modulus of the pinned cylinder (mu = E/3)"),
]

logger = logging.getLogger(__name__)


def viscoelastic_scales(p) -> tuple[float, float]:
    """``(U, L)`` of ``Wi = lambda U / L``: the mean inflow velocity and the radius."""
    return p.velocity, p.radius


def solid_h_default(set_: str) -> float:
    """The default cylinder mesh size in fluid cells: 1.5 for the D sets, 0.7 for the B sets.

    Measured (docs/viscoelastic-record.md, "DLM/FD confined cylinder: the drag"): with
    multipliers on the boundary only (B), points 1.5 fluid cells apart let the flow through
    the cylinder (K 13 % low); 0.7 holds it. With multipliers at every node (D), 1.5 is
    within 0.4 % at h = R/10.
    """
    return 1.5 if SETS[set_][0] else 0.7


def build(p, comm) -> Setup:
    """The DLM/FD setup: the whole channel, the cylinder a stiff disk held fixed.

    The disk (mesh size ``solid_h``, default :func:`solid_h_default` fluid cells)
    is pinned on its upstream half-circle, and its pinned nodes carry
    multipliers too (:attr:`fsi_dlm.spec.problem.Solid.pinned_multipliers`), so the
    fluid is held at rest at every multiplier point of the set, on the whole
    boundary included. Pinned on its whole boundary, the incompressible solid's
    pressure would be defined only up to a constant (a singular system); half is
    enough to hold a disk this stiff (``E = 1e6``: K changes by 6e-6 relative
    to ``E = 1e8``). The engine adds the polymer stress (:mod:`fsi_dlm.physics.polymer`,
    staggered) for ``fluid_model = oldroyd-b``.
    """
    from fsi_dlm.problems import shapes

    R, U = p.radius, p.velocity
    x0, x1, H = -p.inlet_length * R, p.outlet_length * R, 2.0 * R
    s = x1 - x0
    bottom, top = side(1, -H, s), side(1, H, s)

    def inflow(x):
        return np.vstack([1.5 * U * (1.0 - (x[1] / H) ** 2), np.zeros_like(x[1])])

    fluid_domain = rectangle_fluid(
        comm,
        ((x0, -H), (x1, H)),
        p.fluid,
        [
            Boundary("inlet", Velocity(inflow), side(0, x0, s)),
            Boundary("outlet", Free(), side(0, x1, s)),
            Boundary("wall", NoSlip(), lambda x: bottom(x) | top(x)),
        ],
        eta=p.eta,
    )
    (nx, ny) = p.fluid
    h_fluid = max((x1 - x0) / nx, 2 * H / ny)
    h = p.solid_h if p.solid_h is not None else solid_h_default(p.set) * h_fluid
    disk = shapes.Disk((0.0, 0.0), R, min(h, R), name="cylinder")
    cylinder = solid(comm, disk, p.E / 3.0, p.set)
    half = tag_boundaries(
        cylinder.mesh,
        [(1, lambda x: x[0] <= 1e-10 * R), (2, lambda x: np.ones(x.shape[1], dtype=bool))],
    )
    cylinder = dataclasses.replace(
        cylinder,
        facet_tags=half,
        parts={"upstream": 1, "downstream": 2},
        pinned="upstream",
        pinned_multipliers=True,  # the fluid is held at rest at the pinned nodes too
    )
    return Setup(fluid_domain, [cylinder])


def run_summary(p, s: dict) -> dict:
    """The DLM/FD run's ``drag_K``: the cylinder's force x over ``eta U`` (the whole channel)."""
    cylinder = next(r for r in s["solids"] if r["name"] == "cylinder")
    return {
        "drag_K": cylinder["force"][0] / (p.eta * p.velocity),
        "drag": "K = F_x / (eta U), F the cylinder's force (the sum of its multipliers)",
    }
