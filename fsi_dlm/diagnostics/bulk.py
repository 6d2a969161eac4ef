# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The bulk stress of a sliding bi-periodic frame: effective viscosity and normal stress difference.

The volume average of the stress over the frame ``Omega`` (Hwang, Hulsen and
Meijer, J. Comput. Phys. 194, 2004, section 5) is the fluid's part, the
average of ``sigma_f = -p I + 2 eta D(v)`` over the whole frame (the
fictitious fluid in the particles included), plus the particles' part, the
moment of the multipliers::

    <sigma> = (1 / |Omega|) (int_Omega sigma_f dx + sum_k lambda_k x_k^T)

with ``x_k`` the multiplier points (where the coupling evaluated the fluid,
unwrapped: the particle's own coordinates) and ``lambda_k`` the multipliers in
this engine's sign (the fluid's momentum rows carry ``+N_f lambda``, so the
multipliers exert ``-lambda`` on the fluid). Why: the true stress is
divergence free in the cell, so its average is the moment of the tractions
on the cell's boundary; the extended fluid stress has the same tractions
there and the divergence ``-sum lambda_k delta_k``, whose moment is the
correction. With free particles ``sum lambda_k = 0`` and the moment does not
depend on the origin. With external forces between particles (a
suspension's repulsion, ``Setup.forces``) a particle's multipliers sum to
minus its force ``F_i``, and their moment holds ``-F_ij (c_i - c_j)^T`` per
pair, the virial of the pair forces with the separation of the particles'
own (unwrapped) centroids; ``Setup.forces.moment`` replaces it by the
nearest-image separation the force was computed with. Then ``eta_eff =
<sigma_xy> / gamma`` and ``N1 =
<sigma_xx> - <sigma_yy>``; for the empty frame ``<sigma_xy> = eta gamma``,
``N1 = 0`` exactly (the shear is the discrete solution).

Measured (one stiff disk, E = 3e5, Ca = 1e-5, in the 1 x 1 frame, after 3
steps of 0.02; ``phi`` the meshed disk's area): ``(eta_eff / eta - 1) / phi``
= 2.08, 2.01, 2.02, 1.97 at phi = 0.0076, 0.0198, 0.0312, 0.0496 on 64 x 64
cells (2.21, 2.12, 2.05, 1.97 on 32 x 32); the least-squares slope through
the origin on 64 x 64 is 1.99, the 2D dilute limit of rigid disks being 2.
"""

from typing import Any

from mpi4py import MPI

import numpy as np

import ufl
from dolfinx import fem

__all__ = ["BulkStress", "bulk_stress"]


class BulkStress:
    """Records ``<sigma_xy>``, ``N1`` and ``eta_eff`` of a frame at every step.

    Args:
        solver: A :class:`fsi_dlm.engine.solver.DLMSolver` whose fluid has a sliding
            pair (its shear rate from the pair's jump).
        history: The record of a checkpoint to continue.

    Note:
        Collective.
    """

    def __init__(self, solver, history: dict[str, list] | None = None):
        self.gamma = solver.fluid.periodic.shear_rate
        v, p, eta = solver.v, solver.p, solver.eta
        D = ufl.sym(ufl.grad(v))
        dx = ufl.dx(domain=solver.fluid_mesh)
        self._forms = [
            fem.form((-p + 2 * eta * D[0, 0]) * dx),
            fem.form((-p + 2 * eta * D[1, 1]) * dx),
            fem.form(2 * eta * D[0, 1] * dx),
        ]
        comm = solver.comm
        self._volume = comm.allreduce(fem.assemble_scalar(fem.form(1.0 * dx)), op=MPI.SUM)
        keys = ("t", "sigma_xx", "sigma_yy", "sigma_xy", "N1", "eta_eff")
        self.record_ = {k: list((history or {}).get(k, [])) for k in keys}

    def record(self, solver) -> None:
        """Add the bulk stress now (after a step). Collective."""
        s = bulk_stress(solver, self._forms, self._volume)
        r = self.record_
        r["t"].append(float(getattr(solver, "t", None) or getattr(solver, "step", 0)))
        r["sigma_xx"].append(float(s[0, 0]))
        r["sigma_yy"].append(float(s[1, 1]))
        r["sigma_xy"].append(float(0.5 * (s[0, 1] + s[1, 0])))
        r["N1"].append(float(s[0, 0] - s[1, 1]))
        r["eta_eff"].append(float(r["sigma_xy"][-1] / self.gamma))

    def as_dict(self) -> dict[str, Any]:
        """The record, for ``summary.json`` (``bulk``) and the checkpoint."""
        return {k: list(v) for k, v in self.record_.items()}


def bulk_stress(solver, forms=None, volume: float | None = None) -> np.ndarray:
    """The volume average ``<sigma>`` (2 x 2) of the frame now (see the module note).

    Args:
        solver: The :class:`fsi_dlm.engine.solver.DLMSolver` after a solve.
        forms: The compiled fluid-stress integrals (xx, yy, xy) to reuse.
        volume: The frame's area to reuse.

    Note:
        Collective.
    """
    comm = solver.comm
    if forms is None:
        b = BulkStress(solver)
        forms, volume = b._forms, b._volume
    fxx, fyy, fxy = (comm.allreduce(fem.assemble_scalar(f), op=MPI.SUM) for f in forms)
    total = np.array([[fxx, fxy], [fxy, fyy]])
    moment = np.zeros((2, 2))
    geometry = solver.params.geometry_update
    for s in solver.solids:
        mp = s.multipliers
        own = mp._own
        bs = s.W.dofmap.index_map_bs
        x = s.W.tabulate_dof_coordinates()[own, :bs]
        if geometry:  # the points of the last solve: the start of the step (u - du)
            x = x + (s.u.x.array.reshape(-1, bs)[own] - s.du.x.array.reshape(-1, bs)[own])
        lam = s.lam.x.array.reshape(-1, bs)[own]
        moment += lam.T @ x
    moment = comm.allreduce(moment, op=MPI.SUM)
    extra = getattr(getattr(solver, "setup", None), "forces", None)
    if extra is not None and getattr(extra, "moment", None) is not None:
        moment += extra.moment  # external forces: their pairs' separations (the virial)
    return (total + moment) / volume
