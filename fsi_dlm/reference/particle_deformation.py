# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference of one free particle: its linearised static deformation.

To first order in the capillary number the steady particle is the undeformed
one at rest (torque-free at ``omega* = 0``, as in planar elongation): in
:func:`deformation` the consistent surface forces of the torque-free rigid
particle load the solid (meshed in the same gmsh model, sharing the interface
nodes) in incompressible linear elasticity (P2-P1, ``mu = solid.mu``). The
solid is free: the load's projection on the three rigid modes over the loaded
dofs is removed (reported as ``imbalance``), three dofs are pinned (both
components nearest the centre, ``y`` at the node furthest along ``x``; their
reactions vanish for a balanced load) and the rigid motion is removed
afterwards (zero mean displacement and rotation, the L2 projection); the
deformed shape is measured by :func:`fsi_dlm.reference.particle.moments`.

The rigid particle's forces come from :func:`fsi_dlm.reference.particle.torque_free`;
the command is in :mod:`fsi_dlm.reference.generic` (``elongation-particle``).
"""

import math
from typing import Any

from mpi4py import MPI

import numpy as np

import ufl
from dolfinx import default_scalar_type, fem
from fsi_dlm.forms import elasticity_blocks
from fsi_dlm.reference.bodyfitted import SolidResult, gather_p2
from fsi_dlm.reference.common import (
    block_vector,
    constant,
    forces_on_parent,
    parent_dofs,
    solve_blocks,
)
from fsi_dlm.reference.particle import moments, particle, rotation_field, torque_free
from fsi_dlm.spec.problem import Setup
from fsi_dlm.timing import Timings

__all__ = ["deformation"]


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

    area = integral(constant(msh, 1.0))
    c = np.array([integral(X[i]) for i in range(2)]) / area
    mean = np.array([integral(u[i]) for i in range(2)]) / area
    r = X - constant(msh, c)
    spin = integral(r[0] * u[1] - r[1] * u[0]) / integral(ufl.inner(r, r))
    return lambda x: mean + spin * rotation_field(x, c)


def _balance(
    f: np.ndarray, sdofs: np.ndarray, X: np.ndarray, n_own: int, center, comm: MPI.Comm
) -> np.ndarray:
    """Removes from the nodal load ``f`` its projection on the rigid modes over ``sdofs``.

    ``f`` (``(n, 2)``, at the nodes ``X``) is changed in place; ``n_own`` nodes are owned.

    Returns:
        The load's moments on the modes ``[Fx, Fy, T]`` (about ``center``) before.
    """
    modes = [np.tile(e, (len(X), 1)) for e in np.eye(2)] + [rotation_field(X, center)]
    mine = sdofs[sdofs < n_own]
    rm = np.stack([m[mine].ravel() for m in modes])
    gram = comm.allreduce(rm @ rm.T, op=MPI.SUM)
    moment = comm.allreduce(rm @ f[mine].ravel(), op=MPI.SUM)
    coef = np.linalg.solve(gram, moment)
    f[sdofs] -= sum(c * m[sdofs] for c, m in zip(coef, modes, strict=True))
    return moment


def _three_pins(
    W: fem.FunctionSpace, X: np.ndarray, n_own: int, center, comm: MPI.Comm
) -> list[fem.DirichletBC]:
    """Both components pinned at the node nearest the centre, ``y`` at the node furthest along x."""
    d = X[:n_own] - center
    rank_a, ka = _locate(np.linalg.norm(d, axis=1), comm, largest=False)
    xa = comm.bcast(d[ka] if comm.rank == rank_a else None, root=rank_a)
    rank_b, kb = _locate(np.abs(d[:, 0] - xa[0]), comm, largest=True)
    a_dofs = np.array([ka] if comm.rank == rank_a else [], dtype=np.int32)
    b_dofs = np.array([2 * kb + 1] if comm.rank == rank_b else [], dtype=np.int32)
    return [
        fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), a_dofs, W),
        fem.dirichletbc(default_scalar_type(0.0), b_dofs, W.sub(1)),
    ]


def deformation(
    setup: Setup,
    h: float,
    comm: MPI.Comm = MPI.COMM_WORLD,
    h_solid: float | None = None,
    timings: Timings | None = None,
) -> dict[str, Any]:
    """The linearised static deformation of the free particle (collective).

    Returns:
        :func:`~fsi_dlm.reference.particle.torque_free`'s values (the rigid
        particle), ``imbalance`` (``[Fx, Fy, T]`` of the load removed to balance
        it), ``solid`` (a :class:`~fsi_dlm.reference.bodyfitted.SolidResult`: the
        displacement, rigid motion removed), ``reference`` and ``deformed``
        (:func:`~fsi_dlm.reference.particle.moments` of the undeformed and deformed
        solid), ``dofs``; all global but ``solid.u``.
    """
    t = timings if timings is not None else Timings()
    s = particle(setup)
    out = torque_free(setup, h, comm, h_solid, t, keep=True)
    bm, V, fdofs = out.pop("mesh_data"), out.pop("V"), out.pop("particle_dofs")
    force = out.pop("nodal_force")
    center = np.asarray(s.shape.center, dtype=float)
    with t.phase("solid assembly"):
        Vp = fem.functionspace(bm.parent, ("Lagrange", 2))
        val = forces_on_parent(force, V, bm.fluid_cells, Vp, [fdofs])  # (fx, fy, 1) per node
        arr = val.array.reshape(-1, 3)
        sm, scells, stags = bm.solids[0]
        W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
        R = fem.functionspace(sm, ("Lagrange", 1))
        a_uu, a_up, a_pu = elasticity_blocks(W, R, constant(sm, s.mu))
        a_s = fem.form([[a_uu, a_up], [a_pu, None]])
        sm.topology.create_connectivity(1, 2)
        wet = fem.locate_dofs_topological(W, 1, stags.find(2))
        sdofs, spdofs = parent_dofs(W, scells, Vp, wet)
        if not np.all(arr[spdofs, 2] > 0):
            raise RuntimeError(f"solid {s.name!r}: a surface node got no fluid force")
        load = fem.Function(W, name="load")
        f = load.x.array.reshape(-1, 2)
        f[sdofs] = arr[spdofs, :2]
        # balance the load: remove its projection on the rigid modes over the loaded dofs
        X = W.tabulate_dof_coordinates()[:, :2]
        n_own = W.dofmap.index_map.size_local
        moment = _balance(f, sdofs, X, n_own, center, comm)
        bcs = _three_pins(W, X, n_own, center, comm)
        for bc in bcs:
            bc.set(load.x.array)
        b_s = block_vector([load, fem.Function(R)])
    u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
    with t.phase("solid solve"):
        solve_blocks(a_s, b_s, [u, ps], bcs, "particle_solid")
    with t.phase("output"):
        rigid = _rigid_part(u)
        u.x.array.reshape(-1, 2)[:] -= rigid(X)
        u.x.scatter_forward()
        points, values, cells = gather_p2(u, comm)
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
