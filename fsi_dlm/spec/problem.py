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
    A list of :class:`Param`: each becomes an option ``--name`` of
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
knows no particular geometry. Boundary parts are selected by a marker
function of the coordinates (as ``dolfinx.mesh.locate_entities_boundary``
takes) or by the tag of a gmsh physical group, so that the body-fitted
reference (:mod:`fsi_dlm.reference.channel_bar`) can find the same parts on its own mesh.
"""

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.checks import check_memory, check_setup, estimate_unknowns
from fsi_dlm.geometry.meshes import Marker, parse_mesh, tag_boundaries

__all__ = [
    "Boundary",
    "Fluid",
    "Free",
    "NoSlip",
    "Paired",
    "Param",
    "Periodic",
    "SETS",
    "Pressure",
    "Setup",
    "Solid",
    "Traction",
    "Velocity",
    "check_memory",
    "check_setup",
    "check_value",
    "msh_fluid",
    "rectangle_fluid",
    "solid",
]


# -- parameters ------------------------------------------------------------------------
#: Kinds of :class:`Param` and what each accepts.
KINDS = {
    "float": "a number",
    "positive": "a positive number",
    "int": "an integer",
    "count": "a positive integer",
    "mesh": "two positive integers as NXxNY",
    "size": "two positive numbers as LxH",
    "bool": "true or false",
    "str": "a string",
    "path": "a file path",
    "choice": "one of the listed values",
}


@dataclasses.dataclass(frozen=True)
class Param:
    """A parameter of a problem.

    Attributes:
        name: Python name (``bar_width``); the option is ``--bar-width``.
        default: Default value (``None``: unset, allowed for ``path`` only).
        help: One line for ``--help``.
        kind: One of :data:`KINDS` (``positive`` by default).
        choices: Allowed values of a ``choice``.
    """

    name: str
    default: Any
    help: str
    kind: str = "positive"
    choices: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Param {self.name!r}: unknown kind {self.kind!r}")

    @property
    def option(self) -> str:
        """The command-line option, ``--bar-width`` for ``bar_width``."""
        return "--" + self.name.replace("_", "-")


def check_value(param: Param, value: Any) -> Any:
    """``value`` converted to the parameter's kind.

    Raises:
        ConfigError: Naming the parameter and the value if it does not fit.
    """
    kind, name = param.kind, param.name
    what = "a number" if kind in ("float", "positive") else KINDS[kind]
    bad = ConfigError(f"{name} = {value!r}: must be {what}")
    if kind == "mesh":
        return parse_mesh(value, name)
    if kind == "size":
        parts = list(value) if isinstance(value, (list, tuple)) else str(value).lower().split("x")
        try:
            size = tuple(float(v) for v in parts)
        except ValueError:
            raise bad from None
        if len(size) != 2 or not all(math.isfinite(v) and v > 0 for v in size):
            raise bad
        return size
    if kind in ("float", "positive"):
        if isinstance(value, bool):
            raise bad
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise bad from None
        if not math.isfinite(x) or (kind == "positive" and x <= 0):
            raise ConfigError(
                f"{name} = {x!r}: must be finite" + (" and positive" if kind == "positive" else "")
            )
        return x
    if kind in ("int", "count"):
        if isinstance(value, bool):
            raise bad
        if isinstance(value, str) and value.strip().lstrip("-").isdigit():
            value = int(value)
        if not isinstance(value, int) or (kind == "count" and value < 1):
            raise bad
        return int(value)
    if kind == "bool":
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "choice":
        if value not in param.choices:
            raise ConfigError(f"{name} = {value!r}: must be one of {', '.join(param.choices)}")
        return value
    if kind == "path":
        if value is None or value == "":
            return None
        return Path(str(value))
    return str(value)


# -- fluid boundary conditions -----------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class NoSlip:
    """A fixed wall: ``v = 0``."""


@dataclasses.dataclass(frozen=True)
class Velocity:
    """A prescribed velocity: a constant vector (a moving wall) or a profile ``f(x)``.

    Attributes:
        value: ``(vx, vy)``, or a function of the points ``x`` (shape
            ``(3, n)``) returning the velocity there, shape ``(2, n)`` (as
            ``dolfinx.fem.Function.interpolate`` takes).
    """

    value: Sequence[float] | Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]


@dataclasses.dataclass(frozen=True)
class Traction:
    """A prescribed traction ``sigma_f n = t`` (a constant vector)."""

    value: Sequence[float]


@dataclasses.dataclass(frozen=True)
class Pressure:
    """A prescribed normal stress ``sigma_f n = -p n``: a pressure (drop) on an inlet."""

    value: float


@dataclasses.dataclass(frozen=True)
class Free:
    """Free outflow: zero traction, the natural condition of the Stokes form."""


@dataclasses.dataclass(frozen=True)
class Periodic:
    """This part is the periodic image of ``partner``: ``v(x) = v(x - d - s(t) e_t) + jump``.

    The two parts are opposite sides of a rectangular fluid domain, each a
    whole side: this one at the larger coordinate along their normal axis
    (``d`` the distance between them), the partner (condition
    :class:`Paired`) at the smaller. A sliding pair (Lees-Edwards: the image
    moves past its partner) has the tangential shift ``s(t) = shift + rate
    t`` (modulo the side's length, the other pair's period); the engine then
    pairs the sides by L2 projection (``pairing = "mortar"``,
    :mod:`fsi_dlm.fem.periodic`), which is exact for the linear shear at any
    shift and conserves the flux, or nodally (``"nodal"``: each image node
    takes the partner's trace at its shifted point, so the two traces agree
    exactly at the image's nodes, but not between them, and the linear shear
    is not exact unless the shift is a multiple of the cell size).
    The discontinuous pressure needs no condition; with no natural boundary
    left its constant is fixed by a zero mean (as in a closed box).

    Attributes:
        partner: The name of the :class:`Paired` part opposite.
        shift: Tangential shift at ``t = 0``.
        rate: Its rate of change (``gamma H`` for a sliding frame), 0 for none.
        jump: Velocity added across the pair (``(gamma H, 0)``), or None.
        pairing: How a sliding pair is paired: ``"mortar"`` (L2 projection)
            or ``"nodal"`` (interpolation at the shifted nodes); a pair that
            does not slide is paired nodally either way (the two coincide).
    """

    partner: str
    shift: float = 0.0
    rate: float = 0.0
    jump: Sequence[float] | None = None
    pairing: str = "mortar"

    @property
    def sliding(self) -> bool:
        """Whether the image slides (a shift or a rate)."""
        return self.shift != 0.0 or self.rate != 0.0


@dataclasses.dataclass(frozen=True)
class Paired:
    """The partner of a :class:`Periodic` part: its values are copied to the image side."""


Condition = NoSlip | Velocity | Traction | Pressure | Free | Periodic | Paired


@dataclasses.dataclass(frozen=True)
class Boundary:
    """A named part of the fluid boundary and its condition.

    Attributes:
        name: The part's name (``inlet``, ``wall``, ...).
        condition: What holds there.
        marker: ``marker(x) -> bool`` over points ``x`` of shape ``(3, n)``:
            which boundary facets belong to the part (all their vertices).
        tag: Or the facet tag (gmsh physical group) of the part.
    """

    name: str
    condition: Condition
    marker: Marker | None = None
    tag: int | None = None


# -- the setup -------------------------------------------------------------------------
@dataclasses.dataclass
class Fluid:
    """The fluid domain: the mesh covering all of it (the fictitious domain), its boundary.

    Attributes:
        mesh: Quadrilateral mesh of the whole domain.
        facet_tags: Tags of the boundary parts (:func:`tag_boundaries`).
        boundaries: The parts, each with its condition; the parts not listed
            get the natural condition (zero traction).
        eta: Viscosity.
        body_force: Constant body force per unit volume, or None.
        outline: Optional polygon(s) (closed loops of points) of the
            domain's outer boundary, for the body-fitted reference; None for
            a rectangle, which it reads from the mesh's bounding box.
        mean_velocity: The mean of the velocity over the domain, a vector. A
            domain whose parts are all :class:`Periodic`/:class:`Paired` (a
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
    from fsi_dlm.geometry.shapes import MshFile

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
