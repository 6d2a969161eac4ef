# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The gmsh mesh of the body-fitted reference (:mod:`fsi_dlm.reference.bodyfitted`).

One triangle mesh of the fluid domain and the solids, made by fragmenting the
fluid outline with every solid's ``shape.occ()`` (OpenCASCADE), so that the
fluid and the solid regions share their interface nodes. Triangles rather than
quadrilaterals: they conform at any interface, with no recombination
leftovers, and Taylor-Hood P2-P1 is stable on every triangulation. The fluid
and each solid are submeshes of that mesh, with the facet tags of gmsh's
physical curves: :data:`OUTER` on the fluid's outer boundary, ``2 + i`` on the
interface of solid ``i`` (cells: :data:`FLUID`, ``2 + i``).

Also here: the geometric matching of facets to the segments of another mesh's
facets (:func:`segments`, :func:`on_segments`), by which the reference finds a
solid's pinned part and a fluid boundary part given only by a tag, and the
tags of the problem's boundary parts on the fluid's outer boundary
(:func:`outer_tags`).
"""

import contextlib
import dataclasses
import itertools
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.gmsh_mesh import gmsh_model
from fsi_dlm.spec.problem import Setup

__all__ = [
    "FLUID",
    "OUTER",
    "BodyFittedMesh",
    "create_mesh",
    "facets_on",
    "length",
    "on_segments",
    "outer_tags",
    "segments",
    "size_of",
]

#: Cell tag of the fluid region; facet tag of the fluid's outer boundary.
FLUID = OUTER = 1


@dataclasses.dataclass
class BodyFittedMesh:
    """The reference mesh and its fluid and solid submeshes.

    Attributes:
        parent: The whole triangle mesh.
        fluid: The fluid submesh.
        fluid_cells: Its cells -> parent cells.
        fluid_facets: Its facet tags (:data:`OUTER`, ``2 + i``).
        solids: Per solid ``(mesh, cells -> parent cells, facet tags)``.
        h: Mesh size in the fluid.
        h_solid: Mesh size in and near the solids.
    """

    parent: dmesh.Mesh
    fluid: dmesh.Mesh
    fluid_cells: dmesh.EntityMap
    fluid_facets: dmesh.MeshTags
    solids: list[tuple[dmesh.Mesh, dmesh.EntityMap, dmesh.MeshTags]]
    h: float
    h_solid: float


def _bounds(x: npt.NDArray[np.float64], comm: MPI.Comm) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array(
        [comm.allreduce(float(np.min(x[:, i], initial=np.inf)), op=MPI.MIN) for i in (0, 1)]
    )
    hi = np.array(
        [comm.allreduce(float(np.max(x[:, i], initial=-np.inf)), op=MPI.MAX) for i in (0, 1)]
    )
    return lo, hi


def _loops(outline: Any) -> list[npt.NDArray[np.float64]]:
    """``Fluid.outline`` as closed loops: one polygon, or several (outer first, then holes)."""
    try:
        first = np.asarray(outline[0], dtype=float)
        loops = (
            [np.asarray(outline, dtype=float)]
            if first.ndim == 1
            else [np.asarray(loop, dtype=float) for loop in outline]
        )
    except (TypeError, ValueError, IndexError):
        raise ConfigError(f"fluid outline = {outline!r}: must be a polygon (points x, y)") from None
    for loop in loops:
        if loop.ndim != 2 or loop.shape[1] != 2 or len(loop) < 3 or not np.isfinite(loop).all():
            raise ConfigError(f"fluid outline: {loop.tolist()!r} is no polygon of 3 or more points")
    return loops


def _build(gmsh: Any, loops, setup: Setup, h: float, h_solid: float) -> None:
    """Fill the current model: fragmented regions, physical groups, sizes; mesh it."""
    occ, model = gmsh.model.occ, gmsh.model
    names = [s.name for s in setup.solids]
    curve_loops = []
    for loop in loops:
        pts = [occ.addPoint(x, y, 0.0) for x, y in loop]
        lines = [occ.addLine(a, b) for a, b in zip(pts, pts[1:] + pts[:1], strict=True)]
        curve_loops.append(occ.addCurveLoop(lines))
    domain = occ.addPlaneSurface(curve_loops)
    tools = [(2, s.shape.occ()) for s in setup.solids]
    outmap = occ.fragment([(2, domain)], tools)[1] if tools else [[(2, domain)]]
    occ.synchronize()
    everything, pieces = set(outmap[0]), [set(m) for m in outmap[1:]]
    for name, piece in zip(names, pieces, strict=True):
        if not piece <= everything:
            raise ConfigError(f"solid {name!r}: not inside the fluid domain")
    for (a, pa), (b, pb) in itertools.combinations(zip(names, pieces, strict=True), 2):
        if pa & pb:
            raise ConfigError(f"solids {a!r} and {b!r} overlap")
    fluid = sorted(everything - set().union(*pieces))
    if not fluid:
        raise ConfigError("the solids cover the whole fluid domain")

    def boundary(surfaces) -> set[int]:
        return {abs(c) for _, c in model.getBoundary(sorted(surfaces), oriented=False)}

    fluid_curves = boundary(fluid)
    model.addPhysicalGroup(2, [t for _, t in fluid], tag=FLUID, name="fluid")
    interfaces: set[int] = set()
    for i, (name, piece) in enumerate(zip(names, pieces, strict=True)):
        wet = sorted(boundary(piece) & fluid_curves)
        if not wet:
            raise ConfigError(f"solid {name!r}: does not touch the fluid")
        interfaces |= set(wet)
        model.addPhysicalGroup(2, [t for _, t in sorted(piece)], tag=2 + i, name=name)
        model.addPhysicalGroup(1, wet, tag=2 + i, name=f"{name}_surface")
    model.addPhysicalGroup(1, sorted(fluid_curves - interfaces), tag=OUTER, name="outer")
    if h_solid < h:
        field = model.mesh.field
        dist = field.add("Distance")
        field.setNumbers(dist, "CurvesList", sorted(interfaces))
        field.setNumber(dist, "Sampling", 200)
        ramp = field.add("Threshold")
        field.setNumber(ramp, "InField", dist)
        for key, value in (("SizeMin", h_solid), ("SizeMax", h), ("DistMin", 0.0)):
            field.setNumber(ramp, key, value)
        field.setNumber(ramp, "DistMax", 4.0 * h)
        inside = field.add("Constant")
        field.setNumbers(inside, "SurfacesList", sorted(t for p in pieces for _, t in p))
        field.setNumber(inside, "VIn", h_solid)
        field.setNumber(inside, "VOut", h)
        both = field.add("Min")
        field.setNumbers(both, "FieldsList", [ramp, inside])
        field.setAsBackgroundMesh(both)
    model.mesh.generate(2)
    model.mesh.renumberNodes()


def create_mesh(
    setup: Setup, h: float, comm: MPI.Comm, h_solid: float | None = None
) -> BodyFittedMesh:
    """The triangle mesh of the fluid domain and of the solids (collective).

    Args:
        setup: The problem's fluid and solids (each solid with a ``shape``).
        h: Mesh size in the fluid.
        comm: Communicator the mesh is distributed over.
        h_solid: Mesh size in the solids and at their surfaces, growing to
            ``h`` over ``4 h`` (default ``h``).

    Raises:
        ConfigError: A solid without a shape, outside the domain, or overlapping another.
    """
    h_solid = h if h_solid is None else min(h_solid, h)
    for s in setup.solids:
        if s.shape is None or not hasattr(s.shape, "occ"):
            raise ConfigError(f"solid {s.name!r}: has no shape (Solid.shape), so no gmsh geometry")
    fluid = setup.fluid
    if fluid.outline is None:
        lo, hi = _bounds(fluid.mesh.geometry.x, comm)
        loops = [np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])]
    else:
        loops = _loops(fluid.outline)
    options = {
        "Mesh.Algorithm": 6,
        "Mesh.RecombineAll": 0,
        "Mesh.ElementOrder": 1,
        "Mesh.MeshSizeMax": h,
        "Mesh.MeshSizeMin": 0.0,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeExtendFromBoundary": 0 if h_solid < h else 1,
    }
    from dolfinx.io.gmsh import model_to_mesh

    with gmsh_model("bodyfitted", options) if comm.rank == 0 else contextlib.nullcontext() as gmsh:
        error = None
        if comm.rank == 0:
            try:
                _build(gmsh, loops, setup, h, h_solid)
            except ConfigError as e:
                error = (ConfigError, str(e))
            except Exception as e:
                error = (RuntimeError, "body-fitted mesh: gmsh failed: " + " ".join(str(e).split()))
        error = comm.bcast(error, root=0)
        if error is not None:
            raise error[0](error[1])
        data = model_to_mesh(gmsh.model if comm.rank == 0 else None, comm, 0, gdim=2)
    parent, cells, facets = data.mesh, data.cell_tags, data.facet_tags
    tdim = parent.topology.dim
    parent.topology.create_connectivity(tdim - 1, tdim)

    def sub(tag: int):
        msh, cmap, vmap, _ = dmesh.create_submesh(parent, tdim, cells.find(tag))
        return msh, cmap, dmesh.transfer_meshtags_to_submesh(facets, msh, vmap, cmap)

    fm, fcells, ftags = sub(FLUID)
    return BodyFittedMesh(
        parent, fm, fcells, ftags, [sub(2 + i) for i in range(len(setup.solids))], h, h_solid
    )


# -- geometric matching of facets ---------------------------------------------------------
def segments(msh: dmesh.Mesh, facets: npt.NDArray[np.int32], comm: MPI.Comm) -> np.ndarray:
    """The end points of ``facets`` of ``msh`` gathered on every rank, shape ``(m, 2, 2)``."""
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, msh.topology.dim)
    nodes = dmesh.entities_to_geometry(msh, fdim, np.asarray(facets, dtype=np.int32))
    local = msh.geometry.x[nodes[:, :2], :2] if len(facets) else np.zeros((0, 2, 2))
    return np.concatenate(comm.allgather(local.reshape(-1, 2, 2)))


def _turning(segs: npt.NDArray[np.float64], tol: float) -> npt.NDArray[np.float64]:
    """Per segment, the largest angle (0 to pi/2) to a segment sharing an end point."""
    m = len(segs)
    theta = np.zeros(m)
    if m < 2 or m > 3000:  # a long polyline: no estimate (straight parts need none)
        return theta
    d = segs[:, 1] - segs[:, 0]
    d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    ends = segs.reshape(-1, 2)
    e, f = np.nonzero(np.linalg.norm(ends[:, None] - ends[None], axis=2) <= tol)
    j, k = e // 2, f // 2
    keep = j != k
    angle = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", d[j[keep]], d[k[keep]])), 0.0, 1.0))
    np.maximum.at(theta, j[keep], angle)
    return theta


def on_segments(
    x: npt.NDArray[np.float64], segs: npt.NDArray[np.float64], tol: float, rel: float = 0.02
) -> npt.NDArray[np.bool_]:
    """Whether each point ``x`` (n, 2) lies on the polyline(s) of the segments ``segs``.

    A point is on a segment of length ``l`` within ``tol + l (rel + theta / 8)``,
    ``theta`` the segment's largest angle to a neighbour: ``l theta / 8`` is the
    gap between the chords of a curve and another mesh's nodes on that curve.
    """
    out = np.zeros(len(x), dtype=bool)
    if len(segs) == 0 or len(x) == 0:
        return out
    a, d = segs[:, 0], segs[:, 1] - segs[:, 0]
    ll = np.einsum("ij,ij->i", d, d)
    allow = tol + np.sqrt(ll) * (rel + _turning(segs, tol) / 8)
    step = max(1, 2_000_000 // len(segs))
    for i in range(0, len(x), step):
        p = x[i : i + step, None, :] - a[None]
        t = np.clip(np.einsum("nmi,mi->nm", p, d) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
        dist = np.linalg.norm(p - t[..., None] * d[None], axis=2)
        out[i : i + step] = np.any(dist <= allow[None], axis=1)
    return out


def length(msh: dmesh.Mesh, facets: npt.NDArray[np.int32], comm: MPI.Comm) -> float:
    """Total length of the owned ``facets`` of ``msh`` (summed over ``comm``)."""
    fdim = msh.topology.dim - 1
    own = facets[facets < msh.topology.index_map(fdim).size_local].astype(np.int32)
    ends = msh.geometry.x[dmesh.entities_to_geometry(msh, fdim, own)[:, :2], :2] if len(own) else []
    local = float(np.linalg.norm(np.diff(ends, axis=1)[:, 0], axis=1).sum()) if len(own) else 0.0
    return comm.allreduce(local, op=MPI.SUM)


def facets_on(
    msh: dmesh.Mesh, facets: npt.NDArray[np.int32], segs: np.ndarray, tol: float
) -> npt.NDArray[np.int32]:
    """The ``facets`` of ``msh`` whose two vertices and midpoint lie on ``segs``."""
    fdim = msh.topology.dim - 1
    if len(facets) == 0:
        return np.zeros(0, dtype=np.int32)
    nodes = dmesh.entities_to_geometry(msh, fdim, facets)
    ends = msh.geometry.x[nodes[:, :2], :2]
    pts = np.concatenate([ends[:, 0], ends[:, 1], ends.mean(axis=1)])
    ok = on_segments(pts, segs, tol).reshape(3, -1).all(axis=0)
    return facets[ok].astype(np.int32)


def outer_tags(setup: Setup, bm: BodyFittedMesh, tol: float, comm: MPI.Comm) -> dmesh.MeshTags:
    """The fluid's outer facets tagged ``k`` by the ``k``-th boundary part (the first part wins).

    A part given by a marker takes the facets whose vertices it marks; one given by
    a tag only, the facets lying on that part's facets of the DLM fluid mesh
    (within ``tol``).

    Raises:
        ConfigError: A part with neither a marker nor a tag.
    """
    fm, fluid, fdim = bm.fluid, setup.fluid, 1
    fm.topology.create_connectivity(fdim, 2)
    nfacets = fm.topology.index_map(fdim).size_local + fm.topology.index_map(fdim).num_ghosts
    outer = bm.fluid_facets.find(OUTER)
    is_outer = np.zeros(nfacets, dtype=bool)
    is_outer[outer] = True
    taken = np.zeros(nfacets, dtype=np.int32)
    for k, b in enumerate(fluid.boundaries, start=1):
        if b.marker is not None:
            found = dmesh.locate_entities_boundary(fm, fdim, b.marker)
        elif b.tag is not None:
            segs = segments(fluid.mesh, fluid.facet_tags.find(b.tag), comm)
            found = facets_on(fm, outer, segs, tol)
        else:
            raise ConfigError(f"fluid boundary {b.name!r}: has neither a marker nor a tag")
        found = found[is_outer[found] & (taken[found] == 0)]
        taken[found] = k
    tagged = np.flatnonzero(taken).astype(np.int32)
    return dmesh.meshtags(fm, fdim, tagged, taken[tagged])


def size_of(msh: dmesh.Mesh, comm: MPI.Comm) -> float:
    """The larger side of the bounding box of ``msh``."""
    lo, hi = _bounds(msh.geometry.x, comm)
    return float(np.max(hi - lo))
