# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What a problem declares: the fluid domain, its boundary conditions, and the solids.

A *problem* is one Python module (the built-in ones live in
:mod:`fsi_dlm.problems`; a user's is any ``.py`` file) that defines:

``NAME``
    The name, e.g. ``"channel-bar"``.
``DESCRIPTION``
    One line, shown by ``python -m fsi_dlm problems``.
``PARAMETERS``
    A list of :class:`~fsi_dlm.spec.params.Param`: each becomes an option ``--name`` of
    ``python -m fsi_dlm run --problem ...`` and a key of the ``[problem]``
    table of the TOML configuration, with its default and help text.
``build(p, comm) -> Setup``
    Builds the fluid domain and the solids from the parameter values ``p``
    (attributes named as the parameters, plus the engine's options such as
    ``p.set``) on the communicator ``comm``.
``validate(p)`` (optional)
    Checks rules between parameters and raises
    :class:`fsi_dlm.errors.ConfigError` naming the bad value.

The DLM/FD engine (:mod:`fsi_dlm.engine.solver`) reads only the :class:`Setup`; it
knows no particular geometry. This module holds :class:`Fluid`, :class:`Solid`
and :class:`Setup` and the helpers that build them (:func:`rectangle_fluid`,
:func:`msh_fluid`, :func:`solid`). The boundary conditions and
:class:`~fsi_dlm.spec.conditions.Boundary` are defined in
:mod:`fsi_dlm.spec.conditions` and re-exported here, with the checks
``check_setup`` and ``check_memory`` of :mod:`fsi_dlm.geometry.checks`,
so that the engine reads everything of a setup as ``problem.<name>``; the
parameters (:class:`~fsi_dlm.spec.params.Param`) are in :mod:`fsi_dlm.spec.params`.
"""

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.checks import check_memory, check_setup, estimate_unknowns
from fsi_dlm.geometry.meshes import tag_boundaries
from fsi_dlm.spec.conditions import (
    Boundary,
    Condition,
    Free,
    NoSlip,
    Paired,
    Periodic,
    Pressure,
    Traction,
    Velocity,
)

__all__ = [
    "SETS",
    "Boundary",
    "Fluid",
    "Free",
    "NoSlip",
    "Paired",
    "Periodic",
    "Pressure",
    "Setup",
    "Solid",
    "Traction",
    "Velocity",
    "check_memory",
    "check_setup",
    "msh_fluid",
    "rectangle_fluid",
    "solid",
]


@dataclasses.dataclass
class Fluid:
    """The fluid domain: the mesh covering all of it (the fictitious domain), its boundary.

    Attributes:
        mesh: Quadrilateral mesh of the whole domain.
        facet_tags: Tags of the boundary parts
            (:func:`~fsi_dlm.geometry.meshes.tag_boundaries`).
        boundaries: The parts, each with its condition; the parts not listed
            get the natural condition (zero traction).
        eta: Viscosity.
        body_force: Constant body force per unit volume, or None.
        outline: Optional polygon(s) (closed loops of points) of the
            domain's outer boundary, for the body-fitted reference; None for
            a rectangle, which it reads from the mesh's bounding box.
        mean_velocity: The mean of the velocity over the domain, a vector. A
            domain whose parts are all ``Periodic``/``Paired`` (a
            bi-periodic frame) has a constant velocity mode, which this fixes
            (the frame's reference: ``(0, 0)`` for a frame centred at the
            origin in the shear ``(gamma y, 0)``); None otherwise.
    """

    mesh: dmesh.Mesh
    facet_tags: dmesh.MeshTags
    boundaries: list[Boundary]
    eta: float = 1.0
    body_force: Sequence[float] | None = None
    outline: Any = None
    mean_velocity: Sequence[float] | None = None

    def part(self, name: str) -> Boundary:
        """The boundary part called ``name``."""
        for b in self.boundaries:
            if b.name == name:
                return b
        raise KeyError(name)


@dataclasses.dataclass
class Solid:
    """One elastic solid.

    Attributes:
        name: Its name (results go to ``solid_<name>.xdmf`` ...).
        mesh: Its (undeformed) quadrilateral mesh.
        facet_tags: Tags of its boundary parts (may be None if it has none).
        parts: Part name -> tag in ``facet_tags`` (``{"base": 1}``).
        mu: Shear modulus (incompressible Hookean solid: ``mu = E / 3``).
        pinned: The part whose nodes are held fixed (None: a free solid).
        pinned_multipliers: The pinned nodes carry multipliers too (the fluid
            is held at rest there): for a solid held fixed *inside* the fluid,
            e.g. a fixed cylinder pinned on its whole boundary. False (the
            default) for a solid pinned on a fluid wall, whose no-slip
            condition already fixes the fluid there (a multiplier would
            duplicate it and make the system singular).
        distributed: Multipliers at every node (D sets), else on the
            boundary only (B sets).
        fluid_stress: Include the fluid stress inside the solid (SV sets).
        material: ``"linear"`` (the paper's incompressible Hookean solid).
        profile: ``(axis, value)``: the nodes on the line ``x[axis] = value``
            of the undeformed solid form its side profile in ``summary.json``
            (sorted by the other coordinate); None for none.
        shape: What made the mesh (a :mod:`fsi_dlm.geometry.shapes` shape), for the
            body-fitted reference; None if unknown.
        loaded: It carries an external force per unit volume, set at the start
            of every step by the setup's ``forces`` (a particle's repulsion).
    """

    name: str
    mesh: dmesh.Mesh
    mu: float
    facet_tags: dmesh.MeshTags | None = None
    parts: dict[str, int] = dataclasses.field(default_factory=dict)
    pinned: str | None = None
    pinned_multipliers: bool = False
    distributed: bool = True
    fluid_stress: bool = False
    material: str = "linear"
    profile: tuple[int, float] | None = None
    shape: Any = None
    loaded: bool = False

    def pinned_facets(self) -> npt.NDArray[np.int32]:
        """Local indices of the facets of the pinned part (empty for a free solid)."""
        if self.pinned is None:
            return np.zeros(0, dtype=np.int32)
        if self.pinned not in self.parts or self.facet_tags is None:
            raise ConfigError(
                f"solid {self.name!r}: pinned part {self.pinned!r} is not one of its boundary "
                f"parts ({', '.join(self.parts) or 'none'})"
            )
        return self.facet_tags.find(self.parts[self.pinned])


@dataclasses.dataclass
class Setup:
    """What :func:`build` of a problem returns: the fluid and the solids.

    ``forces``, if given, is called at the start of every physical-time step
    as ``forces.apply(solver)``: it sets the body force ``SolidBody.force`` of
    the ``loaded`` solids (explicit in time) and may stop the run by raising
    :class:`fsi_dlm.engine.result.SolverError`; its ``moment`` (2 x 2, or None) is
    added to the multipliers' moment of the bulk stress (:mod:`fsi_dlm.diagnostics.bulk`).
    """

    fluid: Fluid
    solids: list[Solid]
    forces: Any = None


# -- helpers for problem modules ---------------------------------------------------------


def rectangle_fluid(
    comm: MPI.Comm,
    corners: tuple[Sequence[float], Sequence[float]],
    cells: tuple[int, int],
    boundaries: Sequence[Boundary],
    eta: float = 1.0,
    body_force: Sequence[float] | None = None,
) -> Fluid:
    """A rectangular fluid domain meshed with ``nx x ny`` quadrilaterals.

    The boundary parts are given by markers; the tags are 1, 2, ... in the
    order of ``boundaries`` (which is also the priority at corners).

    Note:
        Collective.
    """
    (x0, y0), (x1, y1) = corners
    check_memory(estimate_unknowns(cells), f"fluid mesh {cells[0]}x{cells[1]}")
    msh = dmesh.create_rectangle(
        comm,
        [np.array([x0, y0], dtype=float), np.array([x1, y1], dtype=float)],
        list(cells),
        dmesh.CellType.quadrilateral,
    )
    tagged = [dataclasses.replace(b, tag=i + 1) for i, b in enumerate(boundaries)]
    tags = tag_boundaries(msh, [(b.tag, b.marker) for b in tagged])
    return Fluid(msh, tags, tagged, eta=eta, body_force=body_force)


def msh_fluid(
    comm: MPI.Comm,
    path: str | Path,
    conditions: dict[str, Condition],
    eta: float = 1.0,
    body_force: Sequence[float] | None = None,
) -> Fluid:
    """A fluid domain read from a gmsh ``.msh`` file of quadrilaterals.

    The boundary parts are the file's physical curve groups, by name: each
    named in ``conditions`` gets that condition (the others are free).

    Args:
        comm: Communicator the mesh is distributed over.
        path: The ``.msh`` file (2D, quadrilaterals, named physical groups).
        conditions: Physical group name -> condition.
        eta: Viscosity.
        body_force: Constant body force per unit volume, or None.

    Raises:
        ConfigError: A missing or unreadable file, a mesh that is not of 2D
            quadrilaterals, or a group of ``conditions`` the file lacks.

    Note:
        Collective.
    """
    from fsi_dlm.geometry.msh_file import MshFile

    # read and checked (a 2D quadrilateral mesh, the named groups) as a solid's file is
    mesh = MshFile(path, name="fluid", require=tuple(conditions)).mesh(comm)
    groups = {n: (1, t) for n, t in mesh.parts.items()}
    msh, facet_tags = mesh.mesh, mesh.facet_tags
    boundaries = [Boundary(n, c, tag=int(groups[n][1])) for n, c in conditions.items()]
    return Fluid(msh, facet_tags, boundaries, eta=eta, body_force=body_force)


def solid(
    comm: MPI.Comm,
    shape: Any,
    mu: float,
    set_: str,
    *,
    pinned: str | None = None,
    pinned_multipliers: bool = False,
    material: str = "linear",
    profile: tuple[int, float] | None = None,
    loaded: bool = False,
) -> Solid:
    """A solid of a :mod:`fsi_dlm.geometry.shapes` shape, meshed: what most problems declare.

    Args:
        comm: Communicator the mesh is distributed over.
        shape: The shape (its ``name`` is the solid's).
        mu: Shear modulus.
        set_: The run's set of Table 1 (``p.set``): its multipliers (B or D)
            and fluid-stress option (V or SV).
        pinned: The part held fixed (``"base"``), or None for a free solid.
        pinned_multipliers: The pinned nodes carry multipliers (a solid held
            inside the fluid, not on a wall; see :class:`Solid`).
        material: ``"linear"`` or ``"neo-hookean"``.
        profile: The side profile's line ``(axis, value)``, or None.
        loaded: It carries a body force set at every step (``SolidBody.force``).

    Note:
        Collective.
    """
    mesh = shape.mesh(comm)
    distributed, fluid_stress = SETS[set_]
    return Solid(
        name=shape.name,
        mesh=mesh.mesh,
        mu=mu,
        facet_tags=mesh.facet_tags,
        parts=mesh.parts,
        pinned=pinned,
        pinned_multipliers=pinned_multipliers,
        distributed=distributed,
        fluid_stress=fluid_stress,
        material=material,
        profile=profile,
        shape=shape,
        loaded=loaded,
    )


#: The four sets of Table 1: (multipliers over the whole solid, fluid stress in the solid).
SETS: dict[str, tuple[bool, bool]] = {
    "B_V": (False, False),
    "D_V": (True, False),
    "D_SV": (True, True),
    "B_SV": (False, True),
}
