# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The paper's problem (Myung et al. 2007, section 5.1): an elastic bar pinned in a channel.

Channel ``[0, L] x [0, H]`` (the fluid mesh covers all of it), no-slip on
``y = 0`` and ``y = H``, the traction ``sigma_f n = -dp n`` on the inlet
``x = 0`` and free outflow on ``x = L``. The bar
``[x_c - w/2, x_c + w/2] x [0, h_b]`` is pinned at its base ``y = 0``; with
``--solid-mesh FILE.msh`` any solid shape (a gmsh file whose physical group
``base`` is the pinned part) takes its place. The left side of the bar
(``x = x_c - w/2``; for a mesh file, its leftmost nodes) is the profile of
Figs. 2-8.
"""

import numpy as np

from fsi_dlm.problems import (
    SETS,
    Boundary,
    ConfigError,
    Free,
    NoSlip,
    Param,
    Pressure,
    Setup,
    Solid,
    rectangle_fluid,
    side,
)

__all__ = [
    "DESCRIPTION",
    "NAME",
    "PARAMETERS",
    "bar_box",
    "build",
    "validate",
    "viscoelastic_scales",
]

NAME = "channel-bar"
DESCRIPTION = "the paper's case: an elastic bar (or any --solid-mesh) pinned in a channel"

PARAMETERS = [
    Param("fluid", "50x50", "fluid mesh NXxNY", kind="mesh"),
    Param("solid", "5x25", "solid mesh MXxMY (the built-in bar)", kind="mesh"),
    Param("dp", 1.0, "pressure drop"),
    Param("E", 1.0e5, "Young's modulus (nu = 0.5, mu = E/3)"),
    Param("eta", 1.0, "fluid viscosity"),
    Param("length", 1.0, "channel length"),
    Param("height", 1.0, "channel height"),
    Param("bar_center", 0.5, "x of the bar's bottom centre", kind="float"),
    Param("bar_width", 0.2, "bar width"),
    Param("bar_height", 0.5, "bar height"),
    Param(
        "solid_mesh",
        None,
        "a gmsh .msh file of the solid instead of the bar (pinned part: physical group 'base')",
        kind="path",
    ),
]


def bar_box(p) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower-left and upper-right corners of the undeformed bar."""
    x0 = p.bar_center - 0.5 * p.bar_width
    return (x0, 0.0), (x0 + p.bar_width, p.bar_height)


def viscoelastic_scales(p) -> tuple[float, float]:
    """``(U, L)`` of ``Wi = lambda U / L``: ``U = dp H^2 / (12 eta length)``, ``L = H``.

    ``U`` is the mean velocity of the empty channel's Poiseuille flow under ``dp``.
    """
    return p.dp * p.height**2 / (12.0 * p.eta * p.length), p.height


def validate(p) -> None:
    """The bar lies inside the channel (a mesh file: when read)."""
    if p.solid_mesh is not None:
        return
    (x0, _), (x1, y1) = bar_box(p)
    if x0 <= 0.0 or x1 >= p.length:
        raise ConfigError(
            f"bar_center = {p.bar_center}, bar_width = {p.bar_width}: the bar "
            f"[{x0:g}, {x1:g}] must lie strictly inside the channel (0, {p.length:g})"
        )
    if y1 >= p.height:
        raise ConfigError(
            f"bar_height = {p.bar_height}: must be below the channel height {p.height:g}"
        )


def build(p, comm) -> Setup:
    """The channel and the bar (or the solid of ``solid_mesh``)."""
    from fsi_dlm.problems import shapes

    L, H = p.length, p.height
    s = max(L, H)
    bottom, top = side(1, 0.0, s), side(1, H, s)
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (L, H)),
        p.fluid,
        [
            Boundary("inlet", Pressure(p.dp), side(0, 0.0, s)),
            Boundary("outlet", Free(), side(0, L, s)),
            Boundary("wall", NoSlip(), lambda x: bottom(x) | top(x)),
        ],
        eta=p.eta,
    )
    if p.solid_mesh is None:
        shape = shapes.Rectangle(bar_box(p), p.solid, name="bar")
    else:
        shape = shapes.MshFile(p.solid_mesh, name="bar", require=("base",))
    sm = shape.mesh(comm)
    distributed, fluid_stress = SETS[p.set]
    if p.solid_mesh is None:
        x_left = bar_box(p)[0][0]
    else:
        n = sm.mesh.geometry.index_map().size_local
        x_left = comm.allreduce(float(np.min(sm.mesh.geometry.x[:n, 0], initial=np.inf)), min)
    solid = Solid(
        name="bar",
        mesh=sm.mesh,
        mu=p.E / 3.0,
        facet_tags=sm.facet_tags,
        parts=sm.parts,
        pinned="base",
        distributed=distributed,
        fluid_stress=fluid_stress,
        profile=(0, x_left),
        shape=shape,
    )
    return Setup(fluid, [solid])
