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

**Shape** (:func:`moments`): area, centroid, angle and Taylor deformation
``D = (L - B) / (L + B)`` of the shape ``x = X + u``, exact integrals
``int f(X + u) det(I + grad u) dX`` over the P2 displacement ``u`` (none: the
undeformed mesh).

**Static deformation**: :mod:`fsi_dlm.reference.particle_deformation`.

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
from fsi_dlm.forms import stokes_blocks
from fsi_dlm.geometry.shapes import Ellipse
from fsi_dlm.reference.common import PREFIX, block_vector, constant
from fsi_dlm.reference.mesh import OUTER, create_mesh, outer_tags, size_of
from fsi_dlm.spec.conditions import NoSlip, Velocity
from fsi_dlm.spec.problem import Setup, Solid
from fsi_dlm.timing import Timings

__all__ = [
    "jeffery_omega",
    "moments",
    "orbit",
    "particle",
    "rotated",
    "rotation_field",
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


def _sum_owned(values: np.ndarray, dofs: np.ndarray, n_own: int, comm: MPI.Comm) -> np.ndarray:
    mine = dofs[dofs < n_own]
    return comm.allreduce(np.asarray(values[mine].sum(axis=0), dtype=float), op=MPI.SUM)


def rotation_field(x: np.ndarray, center: np.ndarray) -> np.ndarray:
    """The unit rotation ``(-(y - y_c), x - x_c)`` about ``center`` at the points ``x`` (n, 2)."""
    return np.column_stack([-(x[:, 1] - center[1]), x[:, 0] - center[0]])


def _require_closed_box(fluid, bm, ft: dmesh.MeshTags, comm: MPI.Comm) -> None:
    """A velocity (or no slip) on the whole outer boundary and no body force.

    Raises:
        ConfigError: Otherwise.
    """
    fdim = 1
    outer = bm.fluid_facets.find(OUTER)
    bare = comm.allreduce(
        len(np.setdiff1d(outer[outer < bm.fluid.topology.index_map(fdim).size_local], ft.indices)),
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


def _box_velocity(
    fluid, V: fem.FunctionSpace, ft: dmesh.MeshTags
) -> tuple[fem.Function, list[np.ndarray]]:
    """The problem's velocity on the box's boundary parts, and each part's dofs.

    Where parts meet, the first part's value wins.
    """
    fdim = 1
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
    return g_box, fixed


def _stokes(setup: Setup, bm, comm: MPI.Comm) -> dict[str, Any]:
    """Solve the background flow (particle at rest) and the unit rotation (box at rest).

    Returns:
        ``V``, the particle's velocity dofs ``dofs``, the nodal forces of the fluid on
        the particle in both cases ``forces`` (two (n, 2) arrays over the local dofs of
        ``V``), the dof coordinates ``x``, the particle's ``center`` and the
        ``unknowns``.
    """
    fm, fluid, fdim = bm.fluid, setup.fluid, 1
    center = np.asarray(particle(setup).shape.center, dtype=float)
    ft = outer_tags(setup, bm, 1e-8 * size_of(fluid.mesh, comm), comm)
    _require_closed_box(fluid, bm, ft, comm)
    V, Q = fem.functionspace(fm, ("Lagrange", 2, (2,))), fem.functionspace(fm, ("Lagrange", 1))
    a_vv, a_vp, a_pv = stokes_blocks(V, Q, constant(fm, fluid.eta))
    g_box, fixed = _box_velocity(fluid, V, ft)
    pdofs = fem.locate_dofs_topological(V, fdim, bm.fluid_facets.find(2))
    g_box.x.array.reshape(-1, 2)[pdofs] = 0.0
    g_rot = fem.Function(V)
    x = V.tabulate_dof_coordinates()[:, :2]
    g_rot.x.array.reshape(-1, 2)[pdofs] = rotation_field(x[pdofs], center)
    every = np.unique(np.concatenate([pdofs, *fixed])).astype(np.int32)
    pin = np.arange(min(1, Q.dofmap.index_map.size_local) if comm.rank == 0 else 0, dtype=np.int32)
    bcs = [
        fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), every, V),
        fem.dirichletbc(default_scalar_type(0.0), pin, Q),  # one pressure dof
    ]
    a_pp = constant(fm, 0.0) * ufl.TrialFunction(Q) * ufl.TestFunction(Q) * ufl.dx
    a_f = fem.form([[a_vv, a_vp], [a_pv, a_pp]])
    forces = _reactions(a_f, bcs, (V, Q), (every, pin), (g_box, g_rot), comm)
    total = 2 * V.dofmap.index_map.size_global + Q.dofmap.index_map.size_global
    return {"V": V, "dofs": pdofs, "forces": forces, "x": x, "center": center, "unknowns": total}


def _reactions(
    a_f,
    bcs: list,
    spaces: tuple[fem.FunctionSpace, fem.FunctionSpace],
    fixed: tuple[np.ndarray, np.ndarray],
    boundary_values,
    comm: MPI.Comm,
) -> list[np.ndarray]:
    """Stokes with each of ``boundary_values`` (one factorisation), and its nodal reactions.

    Args:
        a_f: The block form (its pressure block zero, holding the pinned dof).
        bcs: The homogeneous conditions: the velocity at the ``fixed[0]`` dofs,
            the pressure at the ``fixed[1]`` dofs.
        spaces: The velocity and pressure spaces.
        fixed: The velocity dofs with a prescribed value and the pinned pressure dof.
        boundary_values: Velocity functions holding the prescribed values.
        comm: Communicator.

    Returns:
        Per boundary value, the forces of the fluid at the velocity nodes (minus
        the momentum residual without boundary conditions), shape ``(n, 2)``.
    """
    (V, Q), (every, pin) = spaces, fixed
    A = [dolfinx.fem.petsc.assemble_matrix(a) for a in (a_f[0][0], a_f[0][1], a_f[1][0])]
    for M in A:
        M.assemble()
    K = dolfinx.fem.petsc.assemble_matrix(a_f, bcs=bcs, kind="mpi")
    K.assemble()
    ksp = PETSc.KSP().create(comm)
    prefix = f"{PREFIX}particle_fluid_"
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(K)
    unrolled = (2 * every[:, None] + np.arange(2)).ravel()
    forces = []
    with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
        ksp.setFromOptions()
        for g in boundary_values:
            rhs_v, rhs_p = fem.Function(V), fem.Function(Q)
            A[0].mult(g.x.petsc_vec, rhs_v.x.petsc_vec)  # lifting: -A g
            rhs_v.x.petsc_vec.scale(-1.0)
            A[2].mult(g.x.petsc_vec, rhs_p.x.petsc_vec)
            rhs_p.x.petsc_vec.scale(-1.0)
            rhs_v.x.scatter_forward()
            rhs_p.x.scatter_forward()
            rhs_v.x.array[unrolled] = g.x.array[unrolled]
            rhs_p.x.array[pin] = 0.0
            b = block_vector([rhs_v, rhs_p])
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
    return forces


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
            (``nodal_force``, ``V``, ``particle_dofs``) for
            :func:`~fsi_dlm.reference.particle_deformation.deformation`.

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
    rot = rotation_field(x, center)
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
        x, J = X, constant(msh, 1.0)
    else:
        x, J = X + u, ufl.det(ufl.Identity(2) + ufl.grad(u))
    dx = ufl.dx(domain=msh, metadata={"quadrature_degree": 6})

    def integral(f) -> float:
        return comm.allreduce(fem.assemble_scalar(fem.form(f * J * dx)), op=MPI.SUM)

    area = integral(constant(msh, 1.0))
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
