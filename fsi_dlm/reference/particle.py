# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference of one free particle (``pinned=None``) in a closed box.

The check of the DLM/FD free-particle runs (``shear-particle``,
``elongation-particle``) that shares nothing with them but the problem's
:class:`~fsi_dlm.spec.problem.Setup`. The box minus the particle is meshed by gmsh
(:func:`fsi_dlm.reference.mesh.create_mesh`: triangles of size ``h``,
``h_solid`` on and near the particle); Stokes, Taylor-Hood P2-P1, with the
problem's velocities on the whole box boundary and one pressure dof pinned
(the reactions below do not depend on the pressure constant: ``int div w``
vanishes for a rigid field on a closed surface).

**Torque-free rotation** (:func:`torque_free`). Stokes is linear in the
particle's surface velocity ``omega (-(y - y_c), x - x_c)``: its torque is
``T0 + omega T1``, from two solves on one factorisation (particle at rest;
unit rotation with the box at rest). Forces and torques are the consistent
reactions: the residual ``r`` of the assembled momentum equations (no
boundary conditions) at the particle's velocity dofs, ``F_i = -r_i`` on the
particle, summed, and summed against the rotation field,
``T = sum_i F_i . (-(y_i - y_c), x_i - x_c)``; ``omega* = -T0 / T1``. The
particle does not translate: it sits at the centre of a flow odd under
``x -> -x``; the force at ``omega*`` is reported to show that it vanishes.

**Orbit** (:func:`orbit`). ``omega*`` at the angles ``phi_k = (k + 1/2) pi / N``
of the major axis (re-meshed each time); the period
``T = int_0^2pi dphi / |omega*| = 2 (pi / N) sum_k 1 / |omega*(phi_k)|``
(the integrand has period ``pi``; the midpoint rule, spectrally accurate for a
smooth periodic integrand). Jeffery's unbounded rate: :func:`jeffery_omega`.

**Static deformation** (:func:`deformation`). To first order in the capillary
number the steady particle is the undeformed one at rest (torque-free at
``omega* = 0``, as in planar elongation): the consistent surface forces of the
torque-free rigid particle load the solid (meshed in the same gmsh model,
sharing the interface nodes) in incompressible linear elasticity (P2-P1,
``mu = solid.mu``). The solid is free: the load's projection on the three
rigid modes over the loaded dofs is removed (reported as ``imbalance``),
three dofs are pinned (both components nearest the centre, ``y`` at the node
furthest along ``x``; their reactions vanish for a balanced load) and the
rigid motion is removed afterwards (zero mean displacement and rotation, the
L2 projection). :func:`moments`: area, centroid, angle and Taylor deformation
``D = (L - B) / (L + B)`` of the deformed shape ``x = X + u``, exact integrals
``int f(X + u) det(I + grad u) dX`` over the P2 displacement.

The command is in :mod:`fsi_dlm.reference.generic` (``--orbit N``).
"""

import dataclasses
import math
from typing import Any

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import dolfinx.fem.petsc
import dolfinx.la
import ufl
from dolfinx import default_scalar_type, fem
from dolfinx import mesh as dmesh
from fsi_dlm.engine.solver_options import SOLVER_OPTIONS, scoped_options
from fsi_dlm.errors import ConfigError
from fsi_dlm.forms import elasticity_blocks, stokes_blocks
from fsi_dlm.geometry.shapes import Ellipse
from fsi_dlm.reference.bodyfitted import SolidResult, _gather_p2
from fsi_dlm.reference.common import _PREFIX, _block_vector, _parent_dofs, _solve
from fsi_dlm.reference.mesh import OUTER, create_mesh, facets_on, segments, size_of
from fsi_dlm.spec.conditions import NoSlip, Velocity
from fsi_dlm.spec.problem import Setup, Solid
from fsi_dlm.timing import Timings

__all__ = [
    "deformation",
    "jeffery_omega",
    "moments",
    "orbit",
    "particle",
    "rotated",
    "torque_free",
]


def particle(setup: Setup) -> Solid:
    """The setup's one free solid, with an ellipse (or disk) shape.

    Raises:
        ConfigError: Not exactly one solid, a pinned one, or one of another shape.
    """
    if len(setup.solids) != 1 or setup.solids[0].pinned is not None:
        raise ConfigError("the free-particle reference needs exactly one free solid")
    s = setup.solids[0]
    if not isinstance(s.shape, Ellipse):
        raise ConfigError(f"solid {s.name!r}: the free-particle reference needs a disk or ellipse")
    return s


def rotated(setup: Setup, angle: float) -> Setup:
    """The setup with its particle's major axis at ``angle`` (radians) from x."""
    s = particle(setup)
    sh = s.shape
    shape = Ellipse(sh.center, sh.a, sh.b, angle, sh.h, name=sh.name, nodes=sh.nodes)
    return Setup(setup.fluid, [dataclasses.replace(s, shape=shape)])


def jeffery_omega(phi, a: float, b: float, gamma: float) -> np.ndarray:
    """Jeffery's (1922) unbounded 2D rate ``-gamma (a^2 sin^2 + b^2 cos^2) / (a^2 + b^2)``."""
    phi = np.asarray(phi, dtype=float)
    return -gamma * (a**2 * np.sin(phi) ** 2 + b**2 * np.cos(phi) ** 2) / (a**2 + b**2)


def _constant(msh: dmesh.Mesh, value) -> fem.Constant:
    return fem.Constant(msh, np.asarray(value, dtype=default_scalar_type))


def _outer_tags(setup: Setup, bm, comm: MPI.Comm) -> dmesh.MeshTags:
    """The fluid's outer facets tagged ``k`` by boundary part ``k`` (first part wins)."""
    fm, fluid, fdim = bm.fluid, setup.fluid, 1
    tol = 1e-8 * size_of(fluid.mesh, comm)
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
            found = facets_on(
                fm, outer, segments(fluid.mesh, fluid.facet_tags.find(b.tag), comm), tol
            )
        else:
            raise ConfigError(f"fluid boundary {b.name!r}: has neither a marker nor a tag")
        found = found[is_outer[found] & (taken[found] == 0)]
        taken[found] = k
    tagged = np.flatnonzero(taken).astype(np.int32)
    return dmesh.meshtags(fm, fdim, tagged, taken[tagged])


def _sum_owned(values: np.ndarray, dofs: np.ndarray, n_own: int, comm: MPI.Comm) -> np.ndarray:
    mine = dofs[dofs < n_own]
    return comm.allreduce(np.asarray(values[mine].sum(axis=0), dtype=float), op=MPI.SUM)


def _rotation_field(x: np.ndarray, center: np.ndarray) -> np.ndarray:
    return np.column_stack([-(x[:, 1] - center[1]), x[:, 0] - center[0]])


def _stokes(setup: Setup, bm, comm: MPI.Comm) -> dict[str, Any]:
    """Solve the background flow (particle at rest) and the unit rotation (box at rest).

    Returns:
        ``V``, the particle's velocity dofs ``dofs``, the nodal forces of the fluid on
        the particle in both cases ``forces`` (two (n, 2) arrays over the local dofs of
        ``V``) and the unknowns ``dofs_total``.
    """
    fm, fluid, fdim = bm.fluid, setup.fluid, 1
    center = np.asarray(particle(setup).shape.center, dtype=float)
    ft = _outer_tags(setup, bm, comm)
    outer = bm.fluid_facets.find(OUTER)
    bare = comm.allreduce(
        len(np.setdiff1d(outer[outer < fm.topology.index_map(fdim).size_local], ft.indices)),
        op=MPI.SUM,
    )
    for b in fluid.boundaries:
        if not isinstance(b.condition, NoSlip | Velocity):
            bare += 1
    if bare or fluid.body_force is not None:
        raise ConfigError(
            "the free-particle reference needs a closed box: a velocity (or no-slip) on "
            "its whole boundary and no body force"
        )
    V, Q = fem.functionspace(fm, ("Lagrange", 2, (2,))), fem.functionspace(fm, ("Lagrange", 1))
    a_vv, a_vp, a_pv = stokes_blocks(V, Q, _constant(fm, fluid.eta))
    g_box, fixed = fem.Function(V), []
    for k, b in reversed(list(enumerate(fluid.boundaries, start=1))):  # the first part wins
        dofs = fem.locate_dofs_topological(V, fdim, ft.find(k))
        fixed.append(dofs)
        value, c = np.zeros((len(dofs), 2)), b.condition
        if isinstance(c, Velocity) and callable(c.value):
            tmp = fem.Function(V)
            tmp.interpolate(c.value)
            value = tmp.x.array.reshape(-1, 2)[dofs]
        elif isinstance(c, Velocity):
            value[:] = np.asarray(c.value, dtype=float)
        g_box.x.array.reshape(-1, 2)[dofs] = value
    pdofs = fem.locate_dofs_topological(V, fdim, bm.fluid_facets.find(2))
    g_box.x.array.reshape(-1, 2)[pdofs] = 0.0
    g_rot = fem.Function(V)
    x = V.tabulate_dof_coordinates()[:, :2]
    g_rot.x.array.reshape(-1, 2)[pdofs] = _rotation_field(x[pdofs], center)
    every = np.unique(np.concatenate([pdofs, *fixed])).astype(np.int32)
    pin = np.arange(min(1, Q.dofmap.index_map.size_local) if comm.rank == 0 else 0, dtype=np.int32)
    bcs = [
        fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), every, V),
        fem.dirichletbc(default_scalar_type(0.0), pin, Q),  # one pressure dof
    ]
    a_pp = _constant(fm, 0.0) * ufl.TrialFunction(Q) * ufl.TestFunction(Q) * ufl.dx
    a_f = fem.form([[a_vv, a_vp], [a_pv, a_pp]])
    A = [dolfinx.fem.petsc.assemble_matrix(a) for a in (a_f[0][0], a_f[0][1], a_f[1][0])]
    for M in A:
        M.assemble()
    K = dolfinx.fem.petsc.assemble_matrix(a_f, bcs=bcs, kind="mpi")
    K.assemble()
    ksp = PETSc.KSP().create(comm)
    prefix = f"{_PREFIX}particle_fluid_"
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(K)
    unrolled = (2 * every[:, None] + np.arange(2)).ravel()
    forces = []
    with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
        ksp.setFromOptions()
        for g in (g_box, g_rot):
            rhs_v, rhs_p = fem.Function(V), fem.Function(Q)
            A[0].mult(g.x.petsc_vec, rhs_v.x.petsc_vec)  # lifting: -A g
            rhs_v.x.petsc_vec.scale(-1.0)
            A[2].mult(g.x.petsc_vec, rhs_p.x.petsc_vec)
            rhs_p.x.petsc_vec.scale(-1.0)
            rhs_v.x.scatter_forward()
            rhs_p.x.scatter_forward()
            rhs_v.x.array[unrolled] = g.x.array[unrolled]
            rhs_p.x.array[pin] = 0.0
            b = _block_vector([rhs_v, rhs_p])
            sol = dolfinx.fem.petsc.create_vector([V, Q], kind="mpi")
            ksp.solve(b, sol)
            if ksp.getConvergedReason() < 0:
                raise RuntimeError(f"particle fluid solve failed ({ksp.getConvergedReason()})")
            v, p = fem.Function(V), fem.Function(Q)
            dolfinx.fem.petsc.assign(sol, [v, p])
            r = fem.Function(V)  # the residual without boundary conditions
            A[0].mult(v.x.petsc_vec, r.x.petsc_vec)
            A[1].multAdd(p.x.petsc_vec, r.x.petsc_vec, r.x.petsc_vec)
            r.x.scatter_forward()
            forces.append(-r.x.array.reshape(-1, 2).copy())
            b.destroy()
            sol.destroy()
    ksp.destroy()
    for M in [*A, K]:
        M.destroy()
    total = 2 * V.dofmap.index_map.size_global + Q.dofmap.index_map.size_global
    return {"V": V, "dofs": pdofs, "forces": forces, "x": x, "center": center, "unknowns": total}


def _mesh_info(bm) -> dict[str, Any]:
    return {
        "h": float(bm.h),
        "h_solid": float(bm.h_solid),
        "cells": "triangles",
        "elements": "Taylor-Hood P2-P1",
        "fluid_cells": bm.fluid.topology.index_map(2).size_global,
        "solid_cells": [m.topology.index_map(2).size_global for m, _, _ in bm.solids],
    }


def torque_free(
    setup: Setup,
    h: float,
    comm: MPI.Comm = MPI.COMM_WORLD,
    h_solid: float | None = None,
    timings: Timings | None = None,
    keep: bool = False,
) -> dict[str, Any]:
    """The torque-free angular velocity of the rigid particle at its angle (collective).

    Args:
        setup: The problem's fluid and its one free particle (a disk or ellipse).
        h: Mesh size in the fluid.
        comm: Communicator.
        h_solid: Mesh size on and near the particle (default ``h``).
        timings: Where to accumulate the time of each phase.
        keep: Also return the mesh (``mesh_data``) and the nodal forces at ``omega*``
            (``nodal_force``, ``V``, ``particle_dofs``) for :func:`deformation`.

    Returns:
        ``omega`` (``-T0 / T1``), ``torque_coefficients`` ``[T0, T1]``, ``force``
        (``[x, y]``: on the particle turning at ``omega``), ``force_coefficients``
        (``[[F0x, F0y], [F1x, F1y]]``), ``dofs``, ``mesh``; the same on every rank.
    """
    t = timings if timings is not None else Timings()
    particle(setup)
    with t.phase("mesh"):
        bm = create_mesh(setup, h, comm, h_solid)
    with t.phase("fluid"):
        st = _stokes(setup, bm, comm)
    V, dofs, x, center = st["V"], st["dofs"], st["x"], st["center"]
    n_own = V.dofmap.index_map.size_local
    rot = _rotation_field(x, center)
    F = [_sum_owned(f, dofs, n_own, comm) for f in st["forces"]]
    T = [float(_sum_owned(np.einsum("ij,ij->i", f, rot), dofs, n_own, comm)) for f in st["forces"]]
    if not T[1] < 0.0:
        raise RuntimeError(f"rotational resistance T1 = {T[1]:g} is not negative")
    omega = -T[0] / T[1]
    out = {
        "omega": omega,
        "torque_coefficients": T,
        "force": [float(v) for v in F[0] + omega * F[1]],
        "force_coefficients": [[float(v) for v in f] for f in F],
        "dofs": {"fluid": st["unknowns"]},
        "mesh": _mesh_info(bm),
    }
    if keep:
        out.update(
            mesh_data=bm,
            V=V,
            particle_dofs=dofs,
            nodal_force=st["forces"][0] + omega * st["forces"][1],
        )
    return out


def orbit(
    setup: Setup,
    n: int,
    h: float,
    comm: MPI.Comm = MPI.COMM_WORLD,
    h_solid: float | None = None,
    timings: Timings | None = None,
) -> dict[str, Any]:
    """``omega*`` at ``n`` angles ``(k + 1/2) pi / n`` of the major axis, and the period.

    Returns:
        ``phi``, ``omega`` (lists) and ``period``
        ``2 (pi / n) sum_k 1 / |omega*(phi_k)|`` (``inf`` if some ``omega*`` is 0).

    Raises:
        ConfigError: ``n < 1``.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ConfigError(f"orbit = {n!r}: must be a positive integer (angles over half a turn)")
    phi = [(k + 0.5) * math.pi / n for k in range(n)]
    omega = [torque_free(rotated(setup, a), h, comm, h_solid, timings)["omega"] for a in phi]
    rate = np.abs(omega)
    period = float(2 * (math.pi / n) * np.sum(1.0 / rate)) if np.all(rate > 0) else math.inf
    return {"phi": phi, "omega": [float(w) for w in omega], "period": period}


def moments(msh: dmesh.Mesh, u: fem.Function | None = None) -> dict[str, Any]:
    """Area, centroid, angle and Taylor deformation of ``msh`` moved by ``u`` (collective).

    Exact integrals over the deformed shape ``x = X + u(X)``:
    ``int f(x) dx = int f(X + u) det(I + grad u) dX``. With the central second
    moments ``M`` (eigenvalues ``m1 >= m2``), ``L / B = sqrt(m1 / m2)``,
    ``D = (L - B) / (L + B)`` and ``theta = atan2(2 Mxy, Mxx - Myy) / 2`` (the
    major axis from x, in ``(-pi/2, pi/2]``).
    """
    comm = msh.comm
    X = ufl.SpatialCoordinate(msh)
    if u is None:
        x, J = X, _constant(msh, 1.0)
    else:
        x, J = X + u, ufl.det(ufl.Identity(2) + ufl.grad(u))
    dx = ufl.dx(domain=msh, metadata={"quadrature_degree": 6})

    def integral(f) -> float:
        return comm.allreduce(fem.assemble_scalar(fem.form(f * J * dx)), op=MPI.SUM)

    area = integral(_constant(msh, 1.0))
    c = np.array([integral(x[i]) for i in range(2)]) / area
    M = np.array([[integral((x[i] - c[i]) * (x[j] - c[j])) for j in range(2)] for i in range(2)])
    m2, m1 = np.linalg.eigvalsh(M)
    L, B = math.sqrt(max(m1, 0.0)), math.sqrt(max(m2, 0.0))
    theta = 0.5 * math.atan2(2 * M[0, 1], M[0, 0] - M[1, 1])
    return {
        "area": float(area),
        "centroid": [float(v) for v in c],
        "theta": float(theta),
        "D": float((L - B) / (L + B)),
        "second_moments": M.tolist(),
    }


def _locate(values: np.ndarray, comm: MPI.Comm, largest: bool) -> tuple[int, int]:
    """``(rank, local index)`` of the smallest (largest) of the owned ``values`` over ``comm``."""
    sign = -1.0 if largest else 1.0
    k = int(np.argmin(sign * values)) if len(values) else -1
    best = sign * values[k] if len(values) else math.inf
    _, rank = comm.allreduce((float(best), comm.rank), op=MPI.MINLOC)
    return rank, k


def _rigid_part(u: fem.Function):
    """The L2 projection of ``u`` on the rigid motions, as a function of points (n, 2)."""
    msh = u.function_space.mesh
    comm, X = msh.comm, ufl.SpatialCoordinate(msh)

    def integral(f) -> float:
        return comm.allreduce(fem.assemble_scalar(fem.form(f * ufl.dx(domain=msh))), op=MPI.SUM)

    area = integral(_constant(msh, 1.0))
    c = np.array([integral(X[i]) for i in range(2)]) / area
    mean = np.array([integral(u[i]) for i in range(2)]) / area
    r = X - _constant(msh, c)
    spin = integral(r[0] * u[1] - r[1] * u[0]) / integral(ufl.inner(r, r))
    return lambda x: mean + spin * _rotation_field(x, c)


def deformation(
    setup: Setup,
    h: float,
    comm: MPI.Comm = MPI.COMM_WORLD,
    h_solid: float | None = None,
    timings: Timings | None = None,
) -> dict[str, Any]:
    """The linearised static deformation of the free particle (collective).

    Returns:
        :func:`torque_free`'s values (the rigid particle), ``imbalance`` (``[Fx, Fy, T]``
        of the load removed to balance it), ``solid`` (a
        :class:`~fsi_dlm.reference.bodyfitted.SolidResult`: the displacement, rigid motion
        removed), ``reference`` and ``deformed`` (:func:`moments` of the undeformed and
        deformed solid), ``dofs``; all global but ``solid.u``.
    """
    t = timings if timings is not None else Timings()
    s = particle(setup)
    out = torque_free(setup, h, comm, h_solid, t, keep=True)
    bm, V, fdofs = out.pop("mesh_data"), out.pop("V"), out.pop("particle_dofs")
    force = out.pop("nodal_force")
    center = np.asarray(s.shape.center, dtype=float)
    with t.phase("solid assembly"):
        Vp = fem.functionspace(bm.parent, ("Lagrange", 2))
        val = dolfinx.la.vector(Vp.dofmap.index_map, bs=3)  # (fx, fy, 1) per node
        arr = val.array.reshape(-1, 3)
        vd, pd = _parent_dofs(V, bm.fluid_cells, Vp, fdofs)
        arr[pd, :2], arr[pd, 2] = force[vd], 1.0
        val.scatter_reverse(dolfinx.la.InsertMode.add)
        own = arr[: Vp.dofmap.index_map.size_local]
        hit = own[:, 2] > 0
        own[hit, :2] /= own[hit, 2:3]
        val.scatter_forward()
        sm, scells, stags = bm.solids[0]
        W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
        R = fem.functionspace(sm, ("Lagrange", 1))
        a_uu, a_up, a_pu = elasticity_blocks(W, R, _constant(sm, s.mu))
        a_s = fem.form([[a_uu, a_up], [a_pu, None]])
        sm.topology.create_connectivity(1, 2)
        wet = fem.locate_dofs_topological(W, 1, stags.find(2))
        sdofs, spdofs = _parent_dofs(W, scells, Vp, wet)
        if not np.all(arr[spdofs, 2] > 0):
            raise RuntimeError(f"solid {s.name!r}: a surface node got no fluid force")
        load = fem.Function(W, name="load")
        f = load.x.array.reshape(-1, 2)
        f[sdofs] = arr[spdofs, :2]
        # balance the load: remove its projection on the rigid modes over the loaded dofs
        X = W.tabulate_dof_coordinates()[:, :2]
        n_own = W.dofmap.index_map.size_local
        modes = [np.tile(e, (len(X), 1)) for e in np.eye(2)] + [_rotation_field(X, center)]
        mine = sdofs[sdofs < n_own]
        rm = np.stack([m[mine].ravel() for m in modes])
        gram = comm.allreduce(rm @ rm.T, op=MPI.SUM)
        moment = comm.allreduce(rm @ f[mine].ravel(), op=MPI.SUM)
        coef = np.linalg.solve(gram, moment)
        f[sdofs] -= sum(c * m[sdofs] for c, m in zip(coef, modes, strict=True))
        # pin both components nearest the centre and y at the node furthest along x
        d = X[:n_own] - center
        rank_a, ka = _locate(np.linalg.norm(d, axis=1), comm, largest=False)
        xa = comm.bcast(d[ka] if comm.rank == rank_a else None, root=rank_a)
        rank_b, kb = _locate(np.abs(d[:, 0] - xa[0]), comm, largest=True)
        a_dofs = np.array([ka] if comm.rank == rank_a else [], dtype=np.int32)
        b_dofs = np.array([2 * kb + 1] if comm.rank == rank_b else [], dtype=np.int32)
        bcs = [
            fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), a_dofs, W),
            fem.dirichletbc(default_scalar_type(0.0), b_dofs, W.sub(1)),
        ]
        for bc in bcs:
            bc.set(load.x.array)
        b_s = _block_vector([load, fem.Function(R)])
    u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
    with t.phase("solid solve"):
        _solve(a_s, b_s, [u, ps], bcs, "particle_solid")
    with t.phase("output"):
        rigid = _rigid_part(u)
        u.x.array.reshape(-1, 2)[:] -= rigid(X)
        u.x.scatter_forward()
        points, values, cells = _gather_p2(u, comm)
    sdofs_total = 2 * W.dofmap.index_map.size_global + R.dofmap.index_map.size_global
    out["dofs"]["solid"] = sdofs_total
    out.update(
        imbalance=[float(v) for v in moment],
        reference=moments(sm),
        deformed=moments(sm, u),
        solid=SolidResult(
            name=s.name,
            u=u,
            points=points,
            displacement=values,
            cells=cells,
            force=[float(v) for v in moment[:2]],
            load=[0.0, 0.0],
            dofs=sdofs_total,
            max_displacement=float(np.max(np.linalg.norm(values, axis=1), initial=0.0)),
        ),
    )
    return out
