# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Per-step diagnostics of a (deforming, turning) particle, from its deformed solid mesh.

:func:`measure` integrates over the deformed configuration ``x = X + u`` of a solid's
vector Q1 displacement ``u``: each undeformed quadrilateral maps to the deformed bilinear
cell of its four displaced nodes, and the integrals of ``1``, ``x`` and ``(x - c)(x - c)^T``
over that cell are computed exactly by a 4x4 Gauss rule (``det J`` of a bilinear map is
linear in each reference variable, ``x`` bilinear: the integrands are of degree at most 3
in each variable). From them:

* ``area`` and ``centroid`` ``c``;
* the second-moment tensor ``M = int (x - c)(x - c)^T``, whose major eigenvector makes the
  angle ``theta`` with the x axis (radians, in ``(-pi/2, pi/2]``);
* the deformation parameter ``D = (L - B) / (L + B)`` of the ellipse with the same second
  moments (an ellipse of semi-axes ``a``, ``b`` has eigenvalues ``area a^2 / 4``,
  ``area b^2 / 4``, so ``L / B = sqrt(lambda_1 / lambda_2)``);
* ``omega``, the area-weighted mean of the rotation ``(dv_y/dx - dv_x/dy) / 2`` of a vector
  Q1 velocity ``v`` on the same space (e.g. ``du / dt``), its gradient taken with respect to
  the deformed coordinates (the inverse Jacobian of the deformed cell).

Only owned cells are integrated; the sums are reduced over the mesh's communicator, so
every rank gets the same numbers. :class:`ParticleTracker` records them over time and
unwraps ``theta`` so that a turning particle's angle runs on continuously past ``+-pi/2``.
"""

import dataclasses
import math
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

import basix
from dolfinx import fem

__all__ = ["ParticleState", "ParticleTracker", "SolidTrackers", "measure"]

#: Quadrature degree of the cell integrals: 4 Gauss points per direction (exact to degree 7).
QUADRATURE_DEGREE = 7


@dataclasses.dataclass
class ParticleState:
    """A particle's diagnostics at one time.

    Attributes:
        t: Time.
        centroid: Centroid ``(x, y)`` of the deformed particle.
        area: Area of the deformed particle.
        theta: Angle of the major axis from the x axis (radians; unwrapped by a tracker).
        D: Deformation parameter ``(L - B) / (L + B)``.
        omega: Mean rotation rate of the velocity (``nan`` without a velocity).
    """

    t: float
    centroid: tuple[float, float]
    area: float
    theta: float
    D: float
    omega: float


def _q1_tables(cell: basix.CellType) -> tuple[npt.NDArray, npt.NDArray, npt.NDArray]:
    """Gauss weights, Q1 basis values ``(nq, 4)`` and reference gradients ``(2, nq, 4)``."""
    points, weights = basix.make_quadrature(cell, QUADRATURE_DEGREE)
    element = basix.create_element(basix.ElementFamily.P, cell, 1)
    tab = element.tabulate(1, points)  # (3, nq, 4, 1): value, d/dxi, d/deta
    return weights, tab[0, :, :, 0], tab[1:, :, :, 0]


def _cell_nodes(f: fem.Function, n_cells: int) -> npt.NDArray[np.float64]:
    """The values of a vector Q1 function at the nodes of the first ``n_cells`` cells."""
    bs = f.function_space.dofmap.index_map_bs
    values = f.x.array.real.reshape(-1, bs)[:, :2]
    return values[f.function_space.dofmap.list[:n_cells]]


def measure(u: fem.Function, velocity: fem.Function | None = None) -> dict[str, Any]:
    """Area, centroid, orientation, deformation and rotation of a deformed solid (collective).

    Args:
        u: Total displacement, a vector Q1 function on the solid's undeformed mesh (degree-1
            quadrilaterals, gdim 2). Its ghost values are updated (``scatter_forward``).
        velocity: A vector Q1 velocity on the same space as ``u`` (e.g. ``du / dt``), or
            ``None`` (``omega`` is then ``nan``). Its ghost values are updated too.

    Returns:
        ``dict(centroid=(x, y), area=..., theta=..., D=..., omega=...)``, the same on every
        rank.

    Raises:
        ValueError: ``u`` is not a vector Q1 function on quadrilaterals, or ``velocity`` is not
            on the same dofmap.
    """
    W = u.function_space
    msh = W.mesh
    tdim = msh.topology.dim
    if (
        msh.topology.cell_type.name != "quadrilateral"
        or W.dofmap.list.shape[1] != 4
        or W.dofmap.index_map_bs < 2
    ):
        raise ValueError("measure: u must be a vector Q1 function on a quadrilateral mesh")
    if velocity is not None and (
        velocity.function_space.dofmap.index_map_bs != W.dofmap.index_map_bs
        or velocity.function_space.dofmap.list.shape != W.dofmap.list.shape
        or not np.array_equal(velocity.function_space.dofmap.list, W.dofmap.list)
    ):
        raise ValueError("measure: velocity must be on the displacement's function space")
    comm = msh.comm
    n_cells = msh.topology.index_map(tdim).size_local
    weights, phi, dphi = _q1_tables(msh.basix_cell())

    u.x.scatter_forward()
    X = W.tabulate_dof_coordinates()[:, :2]
    xn = X[W.dofmap.list[:n_cells]] + _cell_nodes(u, n_cells)  # (nc, 4, 2) deformed nodes
    xq = np.einsum("qi,cid->cqd", phi, xn)  # Gauss points on the deformed cells
    J = np.einsum("kqi,cid->cqdk", dphi, xn)  # J[c, q, d, k] = dx_d / dxi_k
    detJ = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    dx = weights[None, :] * np.abs(detJ)  # (nc, nq)

    local = np.zeros(3)
    local[0] = dx.sum()
    local[1:] = np.einsum("cq,cqd->d", dx, xq)
    total = np.empty(3)
    comm.Allreduce(local, total, op=MPI.SUM)
    area = float(total[0])
    c = total[1:] / area

    r = xq - c
    local = np.array(
        [
            np.einsum("cq,cq,cq->", dx, r[..., 0], r[..., 0]),
            np.einsum("cq,cq,cq->", dx, r[..., 0], r[..., 1]),
            np.einsum("cq,cq,cq->", dx, r[..., 1], r[..., 1]),
            np.nan,
        ]
    )
    if velocity is not None:
        velocity.x.scatter_forward()
        vn = _cell_nodes(velocity, n_cells)
        # dxi_k / dx_d = inverse of J; grad_x N_i = J^{-T} grad_xi N_i
        Jinv = np.empty_like(J)
        Jinv[..., 0, 0], Jinv[..., 1, 1] = J[..., 1, 1] / detJ, J[..., 0, 0] / detJ
        Jinv[..., 0, 1], Jinv[..., 1, 0] = -J[..., 0, 1] / detJ, -J[..., 1, 0] / detJ
        dN = np.einsum("kqi,cqkd->cqid", dphi, Jinv)  # dN_i / dx_d
        grad = np.einsum("cia,cqid->cqad", vn, dN)  # dv_a / dx_d
        curl = 0.5 * (grad[..., 1, 0] - grad[..., 0, 1])
        local[3] = np.einsum("cq,cq->", dx, curl)
    moments = np.empty(4)
    comm.Allreduce(local, moments, op=MPI.SUM)
    mxx, mxy, myy, rot = (float(m) for m in moments)

    theta = 0.5 * math.atan2(2.0 * mxy, mxx - myy)
    if theta <= -0.5 * math.pi:
        theta += math.pi
    mean, radius = 0.5 * (mxx + myy), math.hypot(0.5 * (mxx - myy), mxy)
    lsq, bsq = math.sqrt(mean + radius), math.sqrt(max(mean - radius, 0.0))
    D = (lsq - bsq) / (lsq + bsq)
    return {
        "centroid": (float(c[0]), float(c[1])),
        "area": area,
        "theta": theta,
        "D": D,
        "omega": rot / area if velocity is not None else math.nan,
    }


def _unwrap(theta: float, previous: float | None) -> float:
    """``theta`` plus the multiple of ``pi`` that brings it nearest to ``previous``."""
    if previous is None or not math.isfinite(previous):
        return theta
    return theta + math.pi * round((previous - theta) / math.pi)


class ParticleTracker:
    """Accumulates :func:`measure` over time for one solid.

    ``theta`` is unwrapped: each new angle is shifted by the multiple of ``pi`` that brings
    it nearest to the previous one (a jump of more than ``pi/2`` is taken for a wrap), so a
    turning particle's angle keeps decreasing (or increasing) continuously.

    Args:
        body_name: The solid's name.
    """

    def __init__(self, body_name: str):
        self.name = body_name
        self.states: list[ParticleState] = []

    def record(
        self, t: float, u: fem.Function, velocity: fem.Function | None = None
    ) -> ParticleState:
        """Measures the particle at time ``t`` and appends the state (collective).

        Args:
            t: Time.
            u: Total displacement (see :func:`measure`).
            velocity: Solid velocity on the same space, or ``None``.

        Returns:
            The state appended, with the unwrapped ``theta``.
        """
        m = measure(u, velocity)
        previous = self.states[-1].theta if self.states else None
        state = ParticleState(
            t=float(t),
            centroid=m["centroid"],
            area=m["area"],
            theta=_unwrap(m["theta"], previous),
            D=m["D"],
            omega=m["omega"],
        )
        self.states.append(state)
        return state

    def as_dict(self) -> dict[str, Any]:
        """The history as plain lists (JSON-able; a missing ``omega`` is ``nan``)."""
        return {
            "name": self.name,
            "t": [s.t for s in self.states],
            "centroid": [[s.centroid[0], s.centroid[1]] for s in self.states],
            "area": [s.area for s in self.states],
            "theta": [s.theta for s in self.states],
            "D": [s.D for s in self.states],
            "omega": [s.omega for s in self.states],
        }

    def csv_rows(self) -> list[dict[str, float]]:
        """One row per time: ``t, x, y, area, theta, D, omega``."""
        return [
            {
                "t": s.t,
                "x": s.centroid[0],
                "y": s.centroid[1],
                "area": s.area,
                "theta": s.theta,
                "D": s.D,
                "omega": s.omega,
            }
            for s in self.states
        ]

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ParticleTracker":
        """A tracker with the history of :meth:`as_dict` (to resume a run from a checkpoint).

        Args:
            d: The output of :meth:`as_dict` (possibly through JSON: ``None`` reads as ``nan``).

        Returns:
            The tracker; the next :meth:`record` unwraps from its last ``theta``.
        """
        tracker = cls(str(d["name"]))

        def num(v: Any) -> float:
            return math.nan if v is None else float(v)

        columns = [d[k] for k in ("t", "centroid", "area", "theta", "D", "omega")]
        if len({len(col) for col in columns}) > 1:
            raise ValueError("ParticleTracker.from_dict: columns of different lengths")
        for t, c, area, theta, D, omega in zip(*columns, strict=True):
            tracker.states.append(
                ParticleState(
                    t=num(t),
                    centroid=(num(c[0]), num(c[1])),
                    area=num(area),
                    theta=num(theta),
                    D=num(D),
                    omega=num(omega),
                )
            )
        return tracker


class SolidTrackers:
    """A :class:`ParticleTracker` for every free solid of a solver, recorded after each step.

    The velocity of a step is its displacement increment over the step
    (``du / dt``); the first record (``t = 0``, or the checkpoint's history)
    has none (``omega`` is ``nan`` there).

    Args:
        solver: The :class:`fsi_dlm.engine.solver.DLMSolver`.
        history: The ``particles`` list of a checkpoint, to continue.

    Note:
        Collective.
    """

    def __init__(self, solver, history: list[dict[str, Any]] | None = None):
        self.bodies = [b for b in solver.solids if b.spec.pinned is None]
        self._velocity = {b.name: fem.Function(b.W) for b in self.bodies}
        if history:
            self.trackers = [ParticleTracker.from_dict(d) for d in history]
        else:
            self.trackers = [ParticleTracker(b.name) for b in self.bodies]
            for b, tr in zip(self.bodies, self.trackers, strict=True):
                tr.record(0.0, b.u)

    def record(self, solver) -> None:
        """Record every free solid after a step of ``solver`` (collective)."""
        dt = getattr(solver, "dt_now", solver.params.dt)
        t = getattr(solver, "t", solver.step * solver.params.dt)
        for b, tr in zip(self.bodies, self.trackers, strict=True):
            vel = self._velocity[b.name]
            vel.x.array[:] = b.du.x.array / dt
            tr.record(t, b.u, vel)

    def as_list(self) -> list[dict[str, Any]]:
        """The ``particles`` records (one per free solid)."""
        return [tr.as_dict() for tr in self.trackers]

    def csv_rows(self) -> list[dict[str, Any]]:
        """All trackers' rows, with the solid's ``name`` first."""
        return [{"name": tr.name, **row} for tr in self.trackers for row in tr.csv_rows()]

    def steady_check(self, tol: float | None):
        """A ``stop`` test for :meth:`fsi_dlm.engine.solver.DLMSolver.run`, or None without ``tol``.

        Steady when, over the last step, every tracked solid's ``D`` and
        ``theta`` changed by less than ``tol`` per unit time (``D`` relative to
        its value, ``theta`` in radians).
        """
        if tol is None:
            return None

        def steady(solver) -> str | None:
            for tr in self.trackers:
                if len(tr.states) < 3:
                    return None
                a, b = tr.states[-2], tr.states[-1]
                dt = b.t - a.t
                rate_d = abs(b.D - a.D) / max(abs(b.D), 1e-300) / dt
                rate_t = abs(b.theta - a.theta) / dt
                if max(rate_d, rate_t) >= tol:
                    return None
            return f"D and theta change by less than steady_tol = {tol:g} per unit time"

        return steady
