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
from fsi_dlm.reference.common import _block_vector, _parent_dofs, _solve
from fsi_dlm.reference.mesh import OUTER, create_mesh, facets_on, length, segments, size_of
from fsi_dlm.spec.conditions import NoSlip, Paired, Periodic, Pressure, Traction, Velocity
from fsi_dlm.spec.problem import Setup
from fsi_dlm.timing import Timings

__all__ = ["P2_ORDER", "SolidResult", "solve"]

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


def _gather_p2(u: fem.Function, comm: MPI.Comm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def _constant(msh: dmesh.Mesh, value) -> fem.Constant:
    return fem.Constant(msh, np.asarray(value, dtype=default_scalar_type))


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
    for s in setup.solids:
        if s.pinned is None:
            raise ConfigError(f"solid {s.name!r}: is not pinned; the reference needs pinned solids")
    for b in setup.fluid.boundaries:
        if isinstance(b.condition, Periodic | Paired):
            raise ConfigError(
                f"fluid boundary {b.name!r}: periodic; the body-fitted reference has no periodic "
                "conditions"
            )
    t = timings if timings is not None else Timings()
    fluid = setup.fluid
    with t.phase("mesh"):
        bm = create_mesh(setup, h, comm, h_solid)
    fm, fdim = bm.fluid, 1
    tol = 1e-8 * size_of(fluid.mesh, comm)

    with t.phase("fluid assembly"):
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
        ft = dmesh.meshtags(fm, fdim, tagged, taken[tagged])
        ds = ufl.Measure("ds", domain=fm, subdomain_data=ft)
        V = fem.functionspace(fm, ("Lagrange", 2, (2,)))
        Q = fem.functionspace(fm, ("Lagrange", 1))
        a_vv, a_vp, a_pv = stokes_blocks(V, Q, _constant(fm, fluid.eta))
        a_f = fem.form([[a_vv, a_vp], [a_pv, None]])
        w, n = ufl.TestFunction(V), ufl.FacetNormal(fm)
        terms = []
        bcs = []  # in priority order: the solids' no-slip, then the parts in order
        solid_dofs = [
            fem.locate_dofs_topological(V, fdim, bm.fluid_facets.find(2 + i))
            for i in range(len(setup.solids))
        ]
        zero = np.zeros(2, dtype=default_scalar_type)
        if solid_dofs:
            bcs.append(fem.dirichletbc(zero, np.unique(np.concatenate(solid_dofs)), V))
        dirichlet = np.zeros(nfacets, dtype=bool)
        for k, b in enumerate(fluid.boundaries, start=1):
            c = b.condition
            if isinstance(c, Pressure):
                terms.append(-_constant(fm, c.value) * ufl.inner(n, w) * ds(k))
            elif isinstance(c, Traction):
                terms.append(ufl.inner(_constant(fm, c.value), w) * ds(k))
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
            terms.append(ufl.inner(_constant(fm, fluid.body_force), w) * ufl.dx)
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
            a_f = fem.form([[a_vv, a_vp], [a_pv, _constant(fm, 0.0) * r_ * q_ * ufl.dx]])
        A = [dolfinx.fem.petsc.assemble_matrix(a) for a in (a_f[0][0], a_f[0][1], a_f[1][0])]
        for M in A:
            M.assemble()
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
        b_f = _block_vector([rhs_v, rhs_p])
    v, p = fem.Function(V, name="velocity"), fem.Function(Q, name="pressure")
    with t.phase("fluid solve"):
        _solve(a_f, b_f, [v, p], bcs + pin, "generic_fluid")
        if pin:
            area, mean = (
                comm.allreduce(fem.assemble_scalar(fem.form(f * ufl.dx(domain=fm))), op=MPI.SUM)
                for f in (_constant(fm, 1.0), p)
            )
            p.x.array[:] -= mean / area

    with t.phase("reaction"):
        r = fem.Function(V)
        A[0].mult(v.x.petsc_vec, r.x.petsc_vec)
        A[1].multAdd(p.x.petsc_vec, r.x.petsc_vec, r.x.petsc_vec)
        r.x.petsc_vec.axpy(-1.0, f_v.x.petsc_vec)
        for M in A:
            M.destroy()
        r.x.scatter_forward()
        force = -r.x.array.reshape(-1, 2)  # of the fluid on the solids
        Vp = fem.functionspace(bm.parent, ("Lagrange", 2))
        val = dolfinx.la.vector(Vp.dofmap.index_map, bs=3)  # (fx, fy, 1) per node
        arr = val.array.reshape(-1, 3)
        for dofs in solid_dofs:
            fdofs, pdofs = _parent_dofs(V, bm.fluid_cells, Vp, dofs)
            arr[pdofs, :2] = force[fdofs]
            arr[pdofs, 2] = 1.0
        val.scatter_reverse(dolfinx.la.InsertMode.add)
        own = arr[: Vp.dofmap.index_map.size_local]
        hit = own[:, 2] > 0
        own[hit, :2] /= own[hit, 2:3]
        val.scatter_forward()

    solids = []
    for i, (solid, (sm, scells, stags)) in enumerate(zip(setup.solids, bm.solids, strict=True)):
        with t.phase("solid assembly"):
            W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
            R = fem.functionspace(sm, ("Lagrange", 1))
            a_uu, a_up, a_pu = elasticity_blocks(W, R, _constant(sm, solid.mu))
            a_s = fem.form([[a_uu, a_up], [a_pu, None]])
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
            bc_s = fem.dirichletbc(zero, fem.locate_dofs_topological(W, fdim, pinned), W)
            wet = fem.locate_dofs_topological(W, fdim, stags.find(2 + i))
            sdofs, spdofs = _parent_dofs(W, scells, Vp, wet)
            got = arr[spdofs]
            if not np.all(got[:, 2] > 0):
                raise RuntimeError(f"solid {solid.name!r}: a surface node got no fluid force")
            load = fem.Function(W, name="load")
            load.x.array.reshape(-1, 2)[sdofs] = got[:, :2]
            n_own_s = W.dofmap.index_map.size_local
            total = _owned_sum(load.x.array.reshape(-1, 2), sdofs, n_own_s, comm)
            if solid_body_force and fluid.body_force is not None:
                z = ufl.TestFunction(W)
                body = dolfinx.fem.petsc.assemble_vector(
                    fem.form(ufl.inner(_constant(sm, fluid.body_force), z) * ufl.dx)
                )
                body.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
                load.x.petsc_vec.axpy(1.0, body)
                body.destroy()
                load.x.scatter_forward()
            bc_s.set(load.x.array)  # the pinned nodes' share goes to the support
            carried = _owned_sum(load.x.array.reshape(-1, 2), np.arange(n_own_s), n_own_s, comm)
            b_s = _block_vector([load, fem.Function(R)])
        u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
        with t.phase("solid solve"):
            _solve(a_s, b_s, [u, ps], [bc_s], f"generic_solid_{i}")
        with t.phase("output"):
            points, values, cells = _gather_p2(u, comm)
        solids.append(
            SolidResult(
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
        )
    times = t.as_dict()
    fluid_dofs = 2 * V.dofmap.index_map.size_global + Q.dofmap.index_map.size_global
    return {
        "solids": solids,
        "velocity": v,
        "pressure": p,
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
