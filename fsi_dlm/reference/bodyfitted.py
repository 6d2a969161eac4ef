# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference of any problem whose solids are all pinned.

The generic counterpart of :mod:`fsi_dlm.reference.channel_bar` (the structured grid of
the paper's channel). From the :class:`~fsi_dlm.spec.problem.Setup` a problem's
``build`` returns, it

1. meshes the fluid domain with the solids cut out, and the solids, in one
   triangle mesh with shared interface nodes (:mod:`fsi_dlm.reference.mesh`:
   gmsh OCC fragments of the fluid outline and each ``solid.shape.occ()``,
   size ``h``, ``h_solid`` in and near the solids);
2. tags the fluid's outer boundary with the problem's
   :class:`~fsi_dlm.spec.problem.Boundary` parts (``marker(x)`` true at all vertices
   of a facet, or, for a part given by a ``tag`` only, the facets lying on
   that part's facets of the DLM fluid mesh; first part first) and solves
   Stokes with Taylor-Hood P2-P1: Dirichlet for ``NoSlip``/``Velocity``
   (constant or profile), ``-p n . w ds`` for ``Pressure``, ``t . w ds`` for
   ``Traction``, the body force, no-slip on every solid surface; with no
   natural part the pressure has zero mean;
3. computes the consistent reaction forces at the solid-surface velocity dofs
   (the residual of the momentum rows without the solids' no-slip, as
   :mod:`fsi_dlm.reference.channel_bar` does) and moves them dof to dof, through a P2
   space on the whole mesh, to each solid's P2 displacement space;
4. solves incompressible linear elasticity (``mu = solid.mu``, P2-P1
   displacement-pressure) of each solid, fixed on its pinned part: the
   reference facets whose vertices and midpoint lie within
   ``1e-8 * size + 0.02 * l`` of a pinned facet (length ``l``) of the DLM
   solid mesh (the 2 % admits the chords of a curved part). The fluid's body
   force also loads the solids (``solid_body_force``), as in the
   fictitious-domain formulation, whose solid region is filled with fluid.

The results folder and the command ``python -m fsi_dlm reference --problem``
are in :mod:`fsi_dlm.reference.generic`; :mod:`fsi_dlm.reference.compare` compares a DLM/FD
run with the folder.
"""

import dataclasses
from typing import Any

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import dolfinx.fem.petsc
import dolfinx.la
import ufl
from dolfinx import default_scalar_type, fem
from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.forms import elasticity_blocks, stokes_blocks
from fsi_dlm.reference.common import (
    block_vector,
    constant,
    forces_on_parent,
    parent_dofs,
    solve_blocks,
)
from fsi_dlm.reference.mesh import (
    OUTER,
    create_mesh,
    facets_on,
    length,
    outer_tags,
    segments,
    size_of,
)
from fsi_dlm.spec.conditions import NoSlip, Paired, Periodic, Pressure, Traction, Velocity
from fsi_dlm.spec.problem import Setup
from fsi_dlm.timing import Timings

__all__ = ["P2_ORDER", "SolidResult", "gather_p2", "solve"]

#: Order of the P2 nodes of a triangle in the ``/P2/cells`` dataset.
P2_ORDER = "v0, v1, v2, m12, m02, m01"


@dataclasses.dataclass
class SolidResult:
    """One solid of :func:`solve` (the arrays are global, the same on every rank).

    Attributes:
        name: The solid's name.
        u: Its displacement (vector P2 on the reference solid, distributed).
        points: The P2 nodes, (n, 2).
        displacement: The displacement there, (n, 2).
        cells: P2 node indices per triangle, (cells, 6), ordered :data:`P2_ORDER`.
        force: Sum of the reaction forces at its surface nodes.
        load: What the solid carries: the same without the pinned nodes, plus
            the body force (with ``solid_body_force``).
        dofs: Displacement plus pressure unknowns.
        max_displacement: Largest ``|u|`` at the nodes.
    """

    name: str
    u: fem.Function
    points: np.ndarray
    displacement: np.ndarray
    cells: np.ndarray
    force: list[float]
    load: list[float]
    dofs: int
    max_displacement: float


def _owned_sum(values: np.ndarray, dofs: np.ndarray, n_own: int, comm: MPI.Comm) -> list[float]:
    mine = dofs[dofs < n_own]
    return [float(v) for v in comm.allreduce(values[mine].sum(axis=0), op=MPI.SUM)]


def gather_p2(u: fem.Function, comm: MPI.Comm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global P2 nodes, values and cells (in :data:`P2_ORDER`) of ``u``, on every rank."""
    W = u.function_space
    imap, msh = W.dofmap.index_map, W.mesh
    n = imap.size_local
    nc = msh.topology.index_map(msh.topology.dim).size_local
    first = imap.local_range[0]
    parts = comm.allgather(
        (
            first,
            W.tabulate_dof_coordinates()[:n, :2],
            u.x.array.reshape(-1, 2)[:n],
            imap.local_to_global(W.dofmap.list[:nc].ravel()).reshape(-1, 6),
        )
    )
    N = imap.size_global
    points, values = np.zeros((N, 2)), np.zeros((N, 2))
    for first_, x, v, _ in parts:
        points[first_ : first_ + len(x)], values[first_ : first_ + len(x)] = x, v
    cells = np.concatenate([c for *_, c in parts]).astype(np.int64)
    xc = points[cells]
    scale = np.linalg.norm(xc[:, 0] - xc[:, 1], axis=1)[:, None]
    for m, (a, b) in zip((3, 4, 5), ((1, 2), (0, 2), (0, 1)), strict=True):
        if not np.all(
            np.linalg.norm(xc[:, m] - 0.5 * (xc[:, a] + xc[:, b]), axis=1) <= 1e-9 * scale[:, 0]
        ):
            raise RuntimeError("unexpected P2 node order of the reference triangles")
    return points, values, cells


@dataclasses.dataclass
class _Flow:
    """The solved Stokes flow around the fixed solids: what the reaction forces need.

    Attributes:
        V: Vector P2 velocity space; ``Q`` the P1 pressure space.
        A: The assembled blocks ``A_vv``, ``A_vp``, ``A_pv`` (no boundary conditions).
        load: The natural terms and the body force, no boundary conditions.
        v: The velocity; ``p`` the pressure.
        solid_dofs: Per solid, the velocity dofs on its surface.
    """

    V: fem.FunctionSpace
    Q: fem.FunctionSpace
    A: list[PETSc.Mat]
    load: fem.Function
    v: fem.Function
    p: fem.Function
    solid_dofs: list[np.ndarray]


def _check(setup: Setup) -> None:
    """Every solid pinned and no periodic part: what the reference can solve."""
    for s in setup.solids:
        if s.pinned is None:
            raise ConfigError(f"solid {s.name!r}: is not pinned; the reference needs pinned solids")
    for b in setup.fluid.boundaries:
        if isinstance(b.condition, Periodic | Paired):
            raise ConfigError(
                f"fluid boundary {b.name!r}: periodic; the body-fitted reference has no periodic "
                "conditions"
            )


def solve(
    setup: Setup,
    h: float,
    comm: MPI.Comm = MPI.COMM_WORLD,
    h_solid: float | None = None,
    solid_body_force: bool = True,
    timings: Timings | None = None,
) -> dict[str, Any]:
    """Solve the body-fitted reference of ``setup`` (collective).

    Args:
        setup: The problem's fluid and solids (every solid pinned, with a shape).
        h: Mesh size in the fluid.
        comm: Communicator.
        h_solid: Mesh size in and near the solids (default ``h``).
        solid_body_force: Whether the fluid's body force also loads the solids.
        timings: Where to accumulate the time of each phase.

    Returns:
        ``solids`` (a :class:`SolidResult` each), ``dofs``, ``mesh`` (sizes and
        cells) and ``timings``; every value but the ``u`` functions is global.

    Raises:
        ConfigError: A free solid, a solid without shape, a part without marker
            or tag, a periodic part, or a pinned part that the reference mesh
            does not find.
    """
    _check(setup)
    t = timings if timings is not None else Timings()
    with t.phase("mesh"):
        bm = create_mesh(setup, h, comm, h_solid)
    fm = bm.fluid
    tol = 1e-8 * size_of(setup.fluid.mesh, comm)
    flow = _stokes(setup, bm, tol, comm, t)
    with t.phase("reaction"):
        Vp, nodal = _reaction(flow, bm)
    body_force = setup.fluid.body_force if solid_body_force else None
    solids = [
        _elasticity(i, solid, bm.solids[i], (Vp, nodal), body_force, tol, comm, t)
        for i, solid in enumerate(setup.solids)
    ]
    times = t.as_dict()
    V, Q = flow.V, flow.Q
    fluid_dofs = 2 * V.dofmap.index_map.size_global + Q.dofmap.index_map.size_global
    return {
        "solids": solids,
        "velocity": flow.v,
        "pressure": flow.p,
        "dofs": {"fluid": fluid_dofs, "solids": sum(s.dofs for s in solids)},
        "mesh": {
            "h": float(bm.h),
            "h_solid": float(bm.h_solid),
            "cells": "triangles",
            "elements": "Taylor-Hood P2-P1 (fluid and solids)",
            "fluid_cells": fm.topology.index_map(2).size_global,
            "solid_cells": [m.topology.index_map(2).size_global for m, _, _ in bm.solids],
        },
        "timings": {k: comm.allreduce(x, op=MPI.MAX) for k, x in sorted(times.items())},
    }


def _conditions(
    setup: Setup, V: fem.FunctionSpace, ft: dmesh.MeshTags, solid_dofs: list[np.ndarray]
) -> tuple[list, list[fem.DirichletBC], np.ndarray]:
    """The fluid's conditions: natural terms, Dirichlet conditions, Dirichlet facets.

    Returns:
        ``(terms, bcs, dirichlet)``: the load's terms (``-p n . w`` on a
        ``Pressure`` part, ``t . w`` on a ``Traction`` part, the body force), the
        Dirichlet conditions in priority order (the solids' no-slip, then the
        parts in order) and which local facets carry one.
    """
    fm, fluid, fdim = V.mesh, setup.fluid, 1
    nfacets = fm.topology.index_map(fdim).size_local + fm.topology.index_map(fdim).num_ghosts
    ds = ufl.Measure("ds", domain=fm, subdomain_data=ft)
    w, n = ufl.TestFunction(V), ufl.FacetNormal(fm)
    terms = []
    bcs = []  # in priority order: the solids' no-slip, then the parts in order
    zero = np.zeros(2, dtype=default_scalar_type)
    if solid_dofs:
        bcs.append(fem.dirichletbc(zero, np.unique(np.concatenate(solid_dofs)), V))
    dirichlet = np.zeros(nfacets, dtype=bool)
    for k, b in enumerate(fluid.boundaries, start=1):
        c = b.condition
        if isinstance(c, Pressure):
            terms.append(-constant(fm, c.value) * ufl.inner(n, w) * ds(k))
        elif isinstance(c, Traction):
            terms.append(ufl.inner(constant(fm, c.value), w) * ds(k))
        elif isinstance(c, NoSlip | Velocity):
            dirichlet[ft.find(k)] = True
            dofs = fem.locate_dofs_topological(V, fdim, ft.find(k))
            if isinstance(c, NoSlip):
                bcs.append(fem.dirichletbc(zero, dofs, V))
            elif callable(c.value):
                g = fem.Function(V)
                g.interpolate(c.value)
                bcs.append(fem.dirichletbc(g, dofs))
            else:
                bcs.append(fem.dirichletbc(np.asarray(c.value, dtype=zero.dtype), dofs, V))
    if fluid.body_force is not None:
        terms.append(ufl.inner(constant(fm, fluid.body_force), w) * ufl.dx)
    return terms, bcs, dirichlet


def _stokes(setup: Setup, bm, tol: float, comm: MPI.Comm, t: Timings) -> _Flow:
    """Stokes flow, Taylor-Hood P2-P1, around the fixed solids (collective).

    With no natural part the pressure is fixed at one dof, then shifted to zero mean.
    """
    fm, fluid, fdim = bm.fluid, setup.fluid, 1
    with t.phase("fluid assembly"):
        ft = outer_tags(setup, bm, tol, comm)
        outer = bm.fluid_facets.find(OUTER)
        V = fem.functionspace(fm, ("Lagrange", 2, (2,)))
        Q = fem.functionspace(fm, ("Lagrange", 1))
        a_vv, a_vp, a_pv = stokes_blocks(V, Q, constant(fm, fluid.eta))
        a_f = fem.form([[a_vv, a_vp], [a_pv, None]])
        solid_dofs = [
            fem.locate_dofs_topological(V, fdim, bm.fluid_facets.find(2 + i))
            for i in range(len(setup.solids))
        ]
        terms, bcs, dirichlet = _conditions(setup, V, ft, solid_dofs)
        f_v = fem.Function(V)  # natural terms and body force, no boundary conditions
        if terms:
            dolfinx.fem.petsc.assemble_vector(f_v.x.petsc_vec, fem.form(sum(terms[1:], terms[0])))
            f_v.x.petsc_vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            f_v.x.scatter_forward()
        # no natural part: fix the pressure at one dof, then shift it to zero mean
        own_outer = outer[outer < fm.topology.index_map(fdim).size_local]
        natural = comm.allreduce(int(np.count_nonzero(~dirichlet[own_outer])), op=MPI.SUM)
        pin = []
        if natural == 0:
            first = np.arange(min(1, Q.dofmap.index_map.size_local) if comm.rank == 0 else 0)
            pin.append(fem.dirichletbc(default_scalar_type(0.0), first.astype(np.int32), Q))
            q_, r_ = ufl.TestFunction(Q), ufl.TrialFunction(Q)  # a zero block holds the pin
            a_f = fem.form([[a_vv, a_vp], [a_pv, constant(fm, 0.0) * r_ * q_ * ufl.dx]])
        A = [dolfinx.fem.petsc.assemble_matrix(a) for a in (a_f[0][0], a_f[0][1], a_f[1][0])]
        for M in A:
            M.assemble()
        b_f = _lifted_rhs(A, f_v, Q, bcs, pin)
    v, p = fem.Function(V, name="velocity"), fem.Function(Q, name="pressure")
    with t.phase("fluid solve"):
        solve_blocks(a_f, b_f, [v, p], bcs + pin, "generic_fluid")
        if pin:
            area, mean = (
                comm.allreduce(fem.assemble_scalar(fem.form(f * ufl.dx(domain=fm))), op=MPI.SUM)
                for f in (constant(fm, 1.0), p)
            )
            p.x.array[:] -= mean / area
    return _Flow(V, Q, A, f_v, v, p, solid_dofs)


def _lifted_rhs(
    A: list[PETSc.Mat], f_v: fem.Function, Q: fem.FunctionSpace, bcs: list, pin: list
) -> PETSc.Vec:
    """The block right-hand side ``(f - A_vv g, -A_pv g)`` with the Dirichlet values set."""
    V = f_v.function_space
    g = fem.Function(V)  # the Dirichlet values; first in ``bcs`` is set last and wins
    for bc in reversed(bcs):
        bc.set(g.x.array)
    rhs_v, rhs_p = fem.Function(V), fem.Function(Q)
    A[0].mult(g.x.petsc_vec, rhs_v.x.petsc_vec)  # lifting: f - A g
    rhs_v.x.petsc_vec.aypx(-1.0, f_v.x.petsc_vec)
    A[2].mult(g.x.petsc_vec, rhs_p.x.petsc_vec)
    rhs_p.x.petsc_vec.scale(-1.0)
    for f in (rhs_v, rhs_p):
        f.x.scatter_forward()
    for bc in reversed(bcs):
        bc.set(rhs_v.x.array)
    for bc in pin:
        bc.set(rhs_p.x.array)
    return block_vector([rhs_v, rhs_p])


def _reaction(flow: _Flow, bm) -> tuple[fem.FunctionSpace, dolfinx.la.Vector]:
    """The fluid's forces on the solids (minus the momentum residual), on the parent's P2 nodes.

    The residual is that of the momentum rows without the solids' no-slip; the
    blocks ``flow.A`` are destroyed.
    """
    V, A, v, p = flow.V, flow.A, flow.v, flow.p
    r = fem.Function(V)
    A[0].mult(v.x.petsc_vec, r.x.petsc_vec)
    A[1].multAdd(p.x.petsc_vec, r.x.petsc_vec, r.x.petsc_vec)
    r.x.petsc_vec.axpy(-1.0, flow.load.x.petsc_vec)
    for M in A:
        M.destroy()
    r.x.scatter_forward()
    force = -r.x.array.reshape(-1, 2)  # of the fluid on the solids
    Vp = fem.functionspace(bm.parent, ("Lagrange", 2))
    return Vp, forces_on_parent(force, V, bm.fluid_cells, Vp, flow.solid_dofs)


def _pinned_facets(solid, sm: dmesh.Mesh, tol: float, comm: MPI.Comm) -> np.ndarray:
    """The reference solid's facets on the pinned part of the DLM solid mesh.

    Raises:
        ConfigError: Their length differs from the part's by more than 2 %.
    """
    fdim = 1
    sm.topology.create_connectivity(fdim, 2)
    ext = dmesh.exterior_facet_indices(sm.topology)
    segs = segments(solid.mesh, solid.pinned_facets(), comm)
    pinned = facets_on(sm, ext, segs, tol)
    want, got_length = (
        length(solid.mesh, solid.pinned_facets(), comm),
        length(sm, pinned, comm),
    )
    if abs(got_length - want) > 0.02 * want:
        raise ConfigError(
            f"solid {solid.name!r}: the reference mesh's facets on its pinned part "
            f"{solid.pinned!r} are {got_length:.6g} long, the part {want:.6g}"
        )
    return pinned


def _elasticity(
    i: int,
    solid,
    mesh: tuple[dmesh.Mesh, dmesh.EntityMap, dmesh.MeshTags],
    nodal: tuple[fem.FunctionSpace, dolfinx.la.Vector],
    body_force,
    tol: float,
    comm: MPI.Comm,
    t: Timings,
) -> SolidResult:
    """Solid ``i``'s linear elasticity (P2-P1), pinned, under the fluid's nodal forces.

    Args:
        i: The solid's index (its surface's facet tag is ``2 + i``).
        solid: The problem's solid.
        mesh: Its reference mesh, cells -> parent cells, facet tags.
        nodal: The parent's P2 space and the fluid's forces at its nodes.
        body_force: The body force that also loads the solid, or None.
        tol: Geometric tolerance.
        comm: Communicator of the reference.
        t: Where to accumulate the time of each phase.
    """
    (sm, scells, stags), (Vp, val) = mesh, nodal
    fdim = 1
    arr = val.array.reshape(-1, 3)
    zero = np.zeros(2, dtype=default_scalar_type)
    with t.phase("solid assembly"):
        W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
        R = fem.functionspace(sm, ("Lagrange", 1))
        a_uu, a_up, a_pu = elasticity_blocks(W, R, constant(sm, solid.mu))
        a_s = fem.form([[a_uu, a_up], [a_pu, None]])
        pinned = _pinned_facets(solid, sm, tol, comm)
        bc_s = fem.dirichletbc(zero, fem.locate_dofs_topological(W, fdim, pinned), W)
        wet = fem.locate_dofs_topological(W, fdim, stags.find(2 + i))
        sdofs, spdofs = parent_dofs(W, scells, Vp, wet)
        got = arr[spdofs]
        if not np.all(got[:, 2] > 0):
            raise RuntimeError(f"solid {solid.name!r}: a surface node got no fluid force")
        load = fem.Function(W, name="load")
        load.x.array.reshape(-1, 2)[sdofs] = got[:, :2]
        n_own_s = W.dofmap.index_map.size_local
        total = _owned_sum(load.x.array.reshape(-1, 2), sdofs, n_own_s, comm)
        if body_force is not None:
            z = ufl.TestFunction(W)
            body = dolfinx.fem.petsc.assemble_vector(
                fem.form(ufl.inner(constant(sm, body_force), z) * ufl.dx)
            )
            body.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            load.x.petsc_vec.axpy(1.0, body)
            body.destroy()
            load.x.scatter_forward()
        bc_s.set(load.x.array)  # the pinned nodes' share goes to the support
        carried = _owned_sum(load.x.array.reshape(-1, 2), np.arange(n_own_s), n_own_s, comm)
        b_s = block_vector([load, fem.Function(R)])
    u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
    with t.phase("solid solve"):
        solve_blocks(a_s, b_s, [u, ps], [bc_s], f"generic_solid_{i}")
    with t.phase("output"):
        points, values, cells = gather_p2(u, comm)
    return SolidResult(
        name=solid.name,
        u=u,
        points=points,
        displacement=values,
        cells=cells,
        force=total,
        load=carried,
        dofs=2 * W.dofmap.index_map.size_global + R.dofmap.index_map.size_global,
        max_displacement=float(np.max(np.linalg.norm(values, axis=1), initial=0.0)),
    )
