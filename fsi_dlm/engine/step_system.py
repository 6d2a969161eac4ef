# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The system of a DLM/FD step at the current configuration: blocks, coupling, right-hand side.

:class:`StepSystem` is the part of :class:`fsi_dlm.engine.solver.DLMSolver`
that builds what :class:`fsi_dlm.engine.linear_system.BlockSystem` solves:
the fixed blocks (the fluid's, the solids', ``N_s`` and ``-N_s^T / dt``), the
coupling blocks at the solids' current points (``N_f``, and ``I``, ``P`` of
the fluid stress; rebuilt as the points move, through ``P`` with periodic
parts), the check that the multiplier points are not too dense for the fluid
mesh, and the right-hand side (the loads, the prescribed velocities' share
of the coupling rows, the velocity jumps of points in a periodic image).

Block order: ``v, p``, then ``u_i, p_i, lambda_i`` for each solid ``i``
(:meth:`StepSystem._block`), then the zero-mean pressure multiplier of a
closed domain.
"""

import logging

from petsc4py import PETSc

import numpy as np

from fsi_dlm.fem.coupling import CollocationError, collocation_coo, fluid_stress_coo
from fsi_dlm.physics.solid import min_edge

__all__ = ["StepSystem"]

#: The solver's log (its messages keep the name of :mod:`fsi_dlm.engine.solver`).
logger = logging.getLogger("fsi_dlm.engine.solver")


class StepSystem:
    """The blocks, coupling and right-hand side of :class:`fsi_dlm.engine.solver.DLMSolver`.

    Uses the solver's fluid (``fluid``, ``V``, ``Q``, ``eta``, ``bcs_f``),
    solids, parameters, ``linear`` (the block system), timings and
    communicator, and keeps its coupling state (``_coupled``, ``_lifting``,
    ``checked_collocation``).
    """

    # -- blocks ------------------------------------------------------------------------
    def _block(self, i: int) -> tuple[int, int, int]:
        """Block indices ``(u, p_s, lambda)`` of solid ``i``."""
        return 2 + 3 * i, 3 + 3 * i, 4 + 3 * i

    def _fixed_blocks(self, steady: bool) -> list[list[PETSc.Mat | None]]:
        fl = self.fluid
        n = 2 + 3 * len(self.solids) + (1 if fl.closed else 0)
        B: list[list[PETSc.Mat | None]] = [[None] * n for _ in range(n)]
        B[0][0], B[0][1], B[1][0] = fl.K_f, fl.G_f, fl.G_fT
        if fl.closed:
            B[1][n - 1], B[n - 1][1] = fl.mean_col, fl.mean_row
        for i, s in enumerate(self.solids):
            u, q, lam = self._block(i)
            if s.nonlinear is None:
                B[u][u], B[u][q], B[q][u] = s.K_s, s.G_s, s.G_sT
            else:  # the tangents change every Newton iterate: a coupling group
                B[u][u], B[q][q] = s.zero_W, s.zero_R
            B[u][lam] = s.N_s
            B[lam][u] = None if steady else s.N_sT_dt
            B[lam][lam] = s.Z
        return B

    # -- coupling ----------------------------------------------------------------------
    def update_coupling(self) -> None:
        """Rebuild ``N_f`` (and ``I``, ``P``) of every solid at its current points.

        Each group is rebuilt with new triplet indices only if its points
        changed cells; else only the values are recomputed, in the same order.

        Note:
            Collective.
        """
        p = self.params
        periodic = self._periodic_time()
        if self._coupled and not p.geometry_update and not periodic:
            return  # points stay at the undeformed positions: nothing to rebuild
        with self.timings.phase("coupling"):
            for i, s in enumerate(self.solids):
                _, _, lb = self._block(i)
                moved = s.moved(p.geometry_update)
                x = self.fluid.wrap_points(s.multipliers.positions(moved))[0]
                cells = s.locators[0].locate(x)
                new = not self._coupled or s.locators[0].changed or periodic
                Nf, _ = collocation_coo(
                    self.V, self.bcs_f, x, s.multipliers.nodes, cells=cells, indices=new
                )
                if periodic:
                    Nf = self.fluid.reduce_coupling(Nf, "rows")
                self.linear.set_coupling(
                    f"multipliers{i}", [(0, lb, Nf), (lb, 0, (Nf[1], Nf[0], Nf[2]))], new
                )
                if s.quadrature is not None:
                    xq = self.fluid.wrap_points(s.quadrature.positions(moved))[0]
                    cells_q = s.locators[1].locate(xq)
                    new = not self._coupled or s.locators[1].changed or periodic
                    I, P = fluid_stress_coo(
                        self.V,
                        self.Q,
                        self.bcs_f,
                        s.quadrature,
                        xq,
                        float(self.eta.value),
                        cells=cells_q,
                        indices=new,
                    )
                    ub = self._block(i)[0]
                    if periodic:
                        I = self.fluid.reduce_coupling(I, "cols")
                    self.linear.set_coupling(f"stress{i}", [(ub, 0, I), (ub, 1, P)], new)
        self._coupled = True
        self._lifting = None  # the points moved: the lifting's triplets anew
        if not self.checked_collocation:
            self.check_collocation()
            self.checked_collocation = True

    def _periodic_time(self) -> bool:
        """Periodic parts: move their sliding pairs to the current time; whether there are any.

        The fluid's reduced blocks change with the shift (the fixed matrix is
        rebuilt: :meth:`_key` holds the fluid's version); the coupling rows
        on the velocity go through ``P`` and are rebuilt with their indices
        at every step (the masters of a slave move with the shift).
        """
        if self.fluid.periodic is None:
            return False
        if self.fluid.set_time(float(getattr(self, "t", 0.0))) and self._coupled:
            # the old factorisation preconditions the new pairing badly (measured, a disk in
            # the 32 x 32 frame, 20 steps: 1454 Krylov iterations, 17 s; refactorising at each
            # step and reusing within its Newton iterations is cheaper)
            self.linear.refactor_next()
        return True

    def check_collocation(self) -> None:
        """Refuse collocation points that the fluid velocity space cannot carry.

        The constraint rows ``N_f^T`` must be linearly independent, or the
        system is singular (the extreme form of the paper's locking, section
        5.4). For each solid this factorises the small Gram matrix ``N_f^T
        N_f`` (one row per multiplier) with MUMPS' null-pivot detection,
        before the big system.

        Raises:
            CollocationError: With the number of dependent constraints.

        Note:
            Collective.
        """
        hf = min_edge(self.fluid_mesh)
        with self.timings.phase("collocation check"):
            for s in self.solids:
                nulls = s.dependent_constraints(
                    self.V, self.bcs_f, self.params.geometry_update, self.fluid.wrap_points
                )
                if nulls > 0:
                    raise CollocationError(
                        f"collocation too dense: {nulls} of the {2 * s.multipliers.size} "
                        f"multiplier constraints at the nodes of solid {s.name!r} are linearly "
                        "dependent on the Q2 fluid velocity, so the system is singular (the "
                        "paper's locking, section 5.4). Use a coarser solid mesh, a finer fluid "
                        "mesh, or the B set (multipliers on the boundary only)."
                    )
                hs = min_edge(s.mesh)
                if hs < hf * (1 - 1e-12) and self.comm.rank == 0:
                    logger.warning(
                        "solid %s: cells (%.3g) are smaller than fluid cells (%.3g): the paper "
                        "reports locking in this regime (section 5.4)",
                        s.name,
                        hs,
                        hf,
                    )

    # -- right-hand side ----------------------------------------------------------------
    def _rhs(self, steady: bool, b: PETSc.Vec) -> None:
        """The right-hand side at the current state, into the flat vector ``b``."""
        b_v = self.fluid.b_v
        if self.polymer is not None:  # Oldroyd-B: tau from the last velocity, and its load
            self.polymer.update()
            b_v = self.polymer.load(b_v)
        blocks = [b_v, self.fluid.b_p]
        for s in self.solids:
            s.rhs(steady)
            blocks += s.rhs_blocks()
        if self.fluid.closed:
            blocks.append(self.fluid.zero_r)
        self.linear.layout.to_flat(blocks, b)
        if self.fluid.lift is not None and self.solids:
            self._add_lifting(b)
        if self.fluid.periodic is not None and self.solids:
            self._add_jumps(b)

    def _add_jumps(self, b: PETSc.Vec) -> None:
        """The velocity jumps of multiplier points in a periodic image, on their constraint rows.

        A point beyond a periodic side is evaluated at its image inside the
        fluid (:meth:`fsi_dlm.physics.fluid.FluidBody.wrap_points`), where the
        velocity differs by the pairs' jumps ``J``: ``v(x) = v(image) + J``, so
        the constraint row ``N_f^T v - ...`` gets ``-J`` on its right-hand side.
        """
        rows, vals = [], []
        p = self.params
        for i, s in enumerate(self.solids):
            _, _, l_b = self._block(i)
            _, jump = self.fluid.wrap_points(s.multipliers.positions(s.moved(p.geometry_update)))
            if self.comm.rank != 0:
                continue  # the points are replicated: rank 0 adds them
            moved = np.flatnonzero(np.abs(jump).max(axis=1) > 0)
            bs = jump.shape[1]
            index = bs * s.multipliers.nodes[moved][:, None] + np.arange(bs)
            rows.append(self.linear.layout.flat_index(l_b, index.ravel()))
            vals.append(-jump[moved].ravel())
        r = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        b.setValues(
            r.astype(PETSc.IntType),
            np.concatenate(vals) if vals else np.zeros(0),
            addv=PETSc.InsertMode.ADD_VALUES,
        )
        b.assemble()

    def _add_lifting(self, b: PETSc.Vec) -> None:
        """Move the prescribed velocities' share of the coupling rows to the right-hand side.

        The coupling blocks leave out the Dirichlet columns of the fluid
        velocity; with nonzero prescribed values ``g`` their share ``-N_f^T
        g`` (and ``-I g`` for SV sets) goes to the right-hand side.
        """
        if self._lifting is None:  # the triplets at the step's points, kept for its iterates
            self._lifting = []
            p = self.params
            for i, s in enumerate(self.solids):
                u_b, _, l_b = self._block(i)
                moved = s.moved(p.geometry_update)
                x = self.fluid.wrap_points(s.multipliers.positions(moved))[0]
                cells = s.locators[0].locate(x)
                (fr, mc, v), _ = collocation_coo(self.V, [], x, s.multipliers.nodes, cells=cells)
                self._lifting.append((self.linear.layout.flat_index(l_b, mc), fr, v))
                if s.quadrature is not None:
                    xq = self.fluid.wrap_points(s.quadrature.positions(moved))[0]
                    cq = s.locators[1].locate(xq)
                    (ir, ic, iv), _ = fluid_stress_coo(
                        self.V, self.Q, [], s.quadrature, xq, float(self.eta.value), cells=cq
                    )
                    self._lifting.append((self.linear.layout.flat_index(u_b, ir), ic, iv))
        # the prescribed values now (they may change with time while the points stay)
        rows = [r for r, _, _ in self._lifting]
        vals = [-self.fluid.prescribed(fc, v) for _, fc, v in self._lifting]
        r = np.concatenate(rows)
        keep = r >= 0
        b.setValues(
            r[keep].astype(PETSc.IntType),
            np.concatenate(vals)[keep],
            addv=PETSc.InsertMode.ADD_VALUES,
        )
        b.assemble()

    def system(self, steady: bool) -> tuple[PETSc.Mat, PETSc.Vec]:
        """The assembled system matrix (AIJ, flat numbering) and right-hand side, now.

        New objects, to be destroyed by the caller; the solver itself
        assembles the whole matrix only to factorise it.

        Note:
            Collective.
        """
        self.linear.set_fixed(self._key(steady), self._fixed_blocks(steady))
        A = self.linear.assembled()
        b = A.createVecLeft()
        self._rhs(steady, b)
        return A, b

    def _key(self, steady: bool) -> tuple:
        """What the fixed blocks depend on: the mode and the time step."""
        return (steady, self.solids[0].dt if self.solids else None, self.fluid.version)
