# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The tagged triangle meshes of the steady Oldroyd-B reference: a channel, the confined cylinder.

:func:`channel_mesh` is the structured channel of the exact Poiseuille checks;
:func:`confined_cylinder_mesh` the gmsh mesh (curved triangles by default) of the
confined-cylinder benchmark, refined at the cylinder and in its wake. Both tag
their boundary facets with :data:`INLET`, :data:`OUTLET`, :data:`WALL`,
:data:`SYMMETRY` and :data:`CYLINDER`, the parts on which
:class:`fsi_dlm.reference.viscoelastic.SteadyOldroydB` sets its conditions.
"""

import contextlib

from mpi4py import MPI

import numpy as np

from dolfinx import mesh as dmesh
from fsi_dlm.geometry.gmsh_mesh import gmsh_model

__all__ = [
    "CYLINDER",
    "INLET",
    "OUTLET",
    "SYMMETRY",
    "WALL",
    "channel_mesh",
    "confined_cylinder_mesh",
]

#: Facet tags of the channel meshes.
INLET, OUTLET, WALL, SYMMETRY, CYLINDER = 1, 2, 3, 4, 5


def channel_mesh(
    comm: MPI.Comm, length: float, half_width: float, nx: int, ny: int
) -> tuple[dmesh.Mesh, dmesh.MeshTags]:
    """Structured triangles of ``[0, length] x [-half_width, half_width]``, facets tagged.

    Returns:
        The mesh and its facet tags (:data:`INLET` x = 0, :data:`OUTLET`,
        :data:`WALL` y = +-half_width).
    """
    msh = dmesh.create_rectangle(
        comm,
        [np.array([0.0, -half_width]), np.array([length, half_width])],
        [nx, ny],
        dmesh.CellType.triangle,
        diagonal=dmesh.DiagonalType.crossed,
    )
    tol = 1e-10 * max(length, half_width)
    parts = {
        INLET: lambda x: np.isclose(x[0], 0.0, atol=tol),
        OUTLET: lambda x: np.isclose(x[0], length, atol=tol),
        WALL: lambda x: np.isclose(np.abs(x[1]), half_width, atol=tol),
    }
    return msh, _tag_facets(msh, parts)


def _tag_facets(msh: dmesh.Mesh, parts: dict) -> dmesh.MeshTags:
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, msh.topology.dim)
    found = {tag: dmesh.locate_entities_boundary(msh, fdim, f) for tag, f in parts.items()}
    facets = np.concatenate(list(found.values()))
    values = np.concatenate([np.full(len(f), tag, dtype=np.int32) for tag, f in found.items()])
    order = np.argsort(facets, kind="stable")
    facets, first = np.unique(facets[order], return_index=True)
    return dmesh.meshtags(msh, fdim, facets.astype(np.int32), values[order][first])


def confined_cylinder_mesh(
    comm: MPI.Comm,
    h_cylinder: float,
    h_far: float | None = None,
    h_wake: float | None = None,
    R: float = 1.0,
    L_in: float = 20.0,
    L_out: float = 20.0,
    half: bool = True,
    wake_length: float = 10.0,
    order: int = 2,
) -> tuple[dmesh.Mesh, dmesh.MeshTags]:
    """The gmsh triangle mesh of the confined cylinder (collective; gmsh on rank 0).

    The channel ``[-L_in, L_out] x [-2R, 2R]`` (blockage ``R / 2R = 0.5``) minus
    the disk of radius ``R`` at the origin; with ``half`` only its upper half
    ``y >= 0`` (the steady flow is symmetric about ``y = 0``). Mesh size
    ``h_cylinder`` on the cylinder and within ``R / 4`` of it, growing linearly to
    ``h_far`` at ``3 R``; ``h_wake`` in the wake ``R < x < R + wake_length R``,
    ``|y| < R / 2`` (where the polymer stress has its thin downstream layer).
    Quadratic (curved) triangles by default: with straight edges the polygonal
    cylinder costs an O(h^2) drag error that hides the discretisation's own.

    Args:
        comm: Communicator the mesh is distributed over.
        h_cylinder: Mesh size at the cylinder.
        h_far: Mesh size away from it (default ``10 h_cylinder``, at most ``R``).
        h_wake: Mesh size in the wake (default ``2 h_cylinder``).
        R: Cylinder radius.
        L_in: Inlet length (upstream of the centre).
        L_out: Outlet length (downstream of the centre).
        half: Mesh the upper half (tag :data:`SYMMETRY` on ``y = 0``).
        wake_length: Length of the refined wake, in radii.
        order: Geometry order of the triangles (1: straight, 2: curved).

    Returns:
        The mesh and its facet tags (:data:`INLET`, :data:`OUTLET`, :data:`WALL`,
        :data:`SYMMETRY`, :data:`CYLINDER`).
    """
    h_far = min(10.0 * h_cylinder, R) if h_far is None else h_far
    h_wake = 2.0 * h_cylinder if h_wake is None else h_wake
    options = {
        "Mesh.Algorithm": 6,
        "Mesh.ElementOrder": order,
        "Mesh.SecondOrderLinear": 0,
        "Mesh.MeshSizeMax": h_far,
        "Mesh.MeshSizeMin": 0.0,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeExtendFromBoundary": 0,
    }
    from dolfinx.io.gmsh import model_to_mesh

    on_root = comm.rank == 0
    with gmsh_model("confined-cylinder", options) if on_root else contextlib.nullcontext() as gmsh:
        if comm.rank == 0:
            occ, model = gmsh.model.occ, gmsh.model
            y0, H = (0.0 if half else -2.0 * R), 2.0 * R
            box = occ.addRectangle(-L_in, y0, 0.0, L_in + L_out, H - y0)
            occ.cut([(2, box)], [(2, occ.addDisk(0.0, 0.0, 0.0, R, R))])
            occ.synchronize()
            curves = _tag_curves(model, R, L_in, L_out, H)
            model.addPhysicalGroup(2, [s for _, s in model.getEntities(2)], tag=1, name="fluid")
            for tag, cs in curves.items():
                if cs:
                    model.addPhysicalGroup(1, cs, tag=tag)
            _size_fields(
                model.mesh.field, curves[CYLINDER], (h_cylinder, h_far, h_wake), R, wake_length
            )
            model.mesh.generate(2)
            model.mesh.renumberNodes()
        data = model_to_mesh(gmsh.model if comm.rank == 0 else None, comm, 0, gdim=2)
    return data.mesh, data.facet_tags


def _tag_curves(model, R: float, L_in: float, L_out: float, H: float) -> dict[int, list[int]]:
    """The gmsh curves of each part (facet tag -> curve tags), by their bounding boxes."""
    curves: dict[int, list[int]] = {t: [] for t in (INLET, OUTLET, WALL, SYMMETRY, CYLINDER)}
    eps = 1e-6 * R
    for _, c in model.getEntities(1):
        x0, y_lo, _, x1, y_hi, _ = model.getBoundingBox(1, c)
        if max(abs(x0), abs(x1), abs(y_lo), abs(y_hi)) <= R + eps:
            curves[CYLINDER].append(c)
        elif x1 < -L_in + eps:
            curves[INLET].append(c)
        elif x0 > L_out - eps:
            curves[OUTLET].append(c)
        elif min(abs(y_lo), abs(y_hi)) > H - eps:
            curves[WALL].append(c)
        else:
            curves[SYMMETRY].append(c)
    return curves


def _size_fields(
    field, cylinder: list[int], sizes: tuple[float, float, float], R: float, wake_length: float
) -> None:
    """The background mesh size: the least of the ring about the cylinder and the wake box.

    ``sizes`` is ``(h_cylinder, h_far, h_wake)`` (see :func:`confined_cylinder_mesh`).
    """
    h_cylinder, h_far, h_wake = sizes
    dist = field.add("Distance")
    field.setNumbers(dist, "CurvesList", cylinder)
    field.setNumber(dist, "Sampling", 400)
    ring = field.add("Threshold")
    field.setNumber(ring, "InField", dist)
    for key, value in (("SizeMin", h_cylinder), ("SizeMax", h_far)):
        field.setNumber(ring, key, value)
    field.setNumber(ring, "DistMin", 0.25 * R)
    field.setNumber(ring, "DistMax", 3.0 * R)
    wake = field.add("Box")
    for key, value in (
        ("VIn", h_wake),
        ("VOut", h_far),
        ("XMin", R),
        ("XMax", R + wake_length * R),
        ("YMin", -0.5 * R),
        ("YMax", 0.5 * R),
        ("Thickness", 1.0 * R),
    ):
        field.setNumber(wake, key, value)
    both = field.add("Min")
    field.setNumbers(both, "FieldsList", [ring, wake])
    field.setAsBackgroundMesh(both)
