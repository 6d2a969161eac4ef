# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The DLM/FD engine: set-up from a problem, pseudo-time loop (section 4.3) and steady mode.

The engine works on what a problem declares (:class:`fsi_dlm.spec.problem.Setup`):
one fluid domain with its boundary conditions and a list of solids. It knows
no particular geometry.

Pseudo-time (the paper's algorithm, sections 4.2-4.3, eqs. 9 and 26-30): at
each step the unknowns are the fluid velocity and pressure and, for each
solid, the displacement and pressure *increments* and the multipliers; the
constraint row is ``N_f^T v = u_inc / dt`` at the current multiplier points
and the solid row carries the accumulated stress as a prestress. After the
solve the increments are added to the totals, the multiplier points (and
Gauss points) move with them and the coupling is rebuilt. Stop at
``t_c = |u_inc| / |u_inc^0| <= tol`` (all solids' displacements together).

Steady mode solves the same fixed point directly: constraint ``N_f^T v = 0``,
solid unknowns the total displacements, then a few fixed-point passes that
move the points to the deformed configuration until the displacement changes
by less than ``tol`` (relative).

Block order of the system: ``v, p``, then ``u_i, p_i, lambda_i`` for each
solid ``i`` (:mod:`fsi_dlm.fem.assembly`); the linear algebra is
:class:`fsi_dlm.engine.linear_system.BlockSystem`'s.
"""

import logging
from collections.abc import Callable

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

from dolfinx import fem
from fsi_dlm.engine.linear_system import SOLVER_OPTIONS, BlockSystem, scoped_options
from fsi_dlm.engine.result import Result, SolverError
from fsi_dlm.fem import assembly
from fsi_dlm.fem.coupling import (
    CollocationError,
    collocation_coo,
    fluid_stress_coo,
    owned_cell_tree,
)
from fsi_dlm.physics.fluid import FluidBody
from fsi_dlm.physics.solid import SolidBody, min_edge
from fsi_dlm.spec import problem
from fsi_dlm.timing import Timings

__all__ = [
    "SOLVER_OPTIONS",
    "DLMSolver",
    "Result",
    "SolverError",
    "scoped_options",
]

logger = logging.getLogger(__name__)

#: Newton's method within a step (neo-Hookean solids): at most this many iterations,
#: until the solution changes by less than ``NEWTON_RTOL`` relative to its size.
NEWTON_MAX_ITERATIONS = 25
NEWTON_RTOL = 1e-9
#: Krylov tolerance of Newton's k-th linear solve: ``NEWTON_KRYLOV_RTOL ** k``, down to the
#: loop's tolerance (inexact Newton: the early updates need not be exact).
NEWTON_KRYLOV_RTOL = 1e-3


def _first(name: str, doc: str) -> property:
    """A read-only attribute of the first solid (problems with one solid read like the paper's)."""
    return property(lambda self: getattr(self.solids[0], name), doc=doc)


class DLMSolver:
    """DLM/FD solver of one problem for one parameter set.

    Args:
        params: Validated run parameters (:class:`fsi_dlm.problems.parameters.Parameters`:
            the engine's options and the problem's values).
        comm: Communicator the meshes are distributed over.
        timings: Where to accumulate the time of each phase.
        petsc_options: Extra PETSc options for the solver (prefix ``fsi_dlm_``),
            e.g. ``{"mat_mumps_icntl_4": 2}``.
        setup: The fluid and solids; built from ``params.problem`` if not given.

    Attributes:
        solids: One :class:`fsi_dlm.physics.solid.SolidBody` per solid.
        v: Fluid velocity (vector Q2) of the last solve.
        p: Fluid pressure (P1 discontinuous) of the last solve.
        linear: The :class:`fsi_dlm.engine.linear_system.BlockSystem`.

    The first solid's fields are also reachable as ``u, ps, lam, W, R,
    solid_mesh, multipliers, mu``.

    Note:
        Collective.
    """

    def __init__(
        self,
        params,
        comm: MPI.Comm = MPI.COMM_WORLD,
        timings: Timings | None = None,
        petsc_options: dict[str, object] | None = None,
        setup: problem.Setup | None = None,
    ):
        self.params = params
        self.comm = comm
        self.timings = t = timings if timings is not None else Timings()
        with t.phase("mesh"):
            if setup is None:
                setup = params.build(comm)
            periodic = any(
                isinstance(b.condition, problem.Periodic) for b in setup.fluid.boundaries
            )
            if not periodic:
                problem.check_setup(setup)
        self.setup = setup
        self.fluid = fl = FluidBody(setup.fluid, t)
        if periodic:  # solids may straddle a periodic side: their images must be in the fluid
            problem.check_setup(setup, wrap=lambda x: fl.wrap_points(x)[0])
        self.fluid_mesh = fm = fl.mesh
        self.facet_tags, self.V, self.Q, self.eta, self.bcs_f = (
            fl.facet_tags,
            fl.V,
            fl.Q,
            fl.eta,
            fl.bcs,
        )
        self.v = fem.Function(self.V, name="velocity")
        self.p = fem.Function(self.Q, name="pressure")

        with t.phase("coupling"):
            self.fluid_tree = owned_cell_tree(fm)
        self.solids = [SolidBody(s, fm, self.fluid_tree, params.dt, t) for s in setup.solids]
        unknowns = [self.v, self.p] + [f for s in self.solids for f in s.unknowns()]
        self._unknowns = [f.x.petsc_vec for f in unknowns]
        self._unknowns[0] = fl.velocity_unknown(self.v)  # the reduced one with periodic parts
        if fl.closed:  # the zero-mean pressure multiplier, last
            self._unknowns.append(fl.r)
        self._functions = unknowns
        self.linear = BlockSystem(
            self._unknowns, comm, params.solver, petsc_options, timings=self.timings
        )
        self._coupled = False
        #: the coupling triplets of the lifting at the current points (:meth:`_add_lifting`)
        self._lifting: list | None = None
        self.checked_collocation = False
        self.newton_iterations = 0
        self.schur = None  # a fsi_dlm.engine.schur.FluidSchur in physical time, where eligible
        self._fluid_factorisations = 0  # the Schur path's
        self._last_increments = None  # (dt, {solid: du}) of the last physical-time step
        #: The Oldroyd-B polymer stress (:class:`fsi_dlm.physics.polymer.PolymerStress`) of a problem
        #: run with ``fluid_model = oldroyd-b``, else None (Newtonian).
        from fsi_dlm.physics.polymer import attach

        self.polymer = attach(self, params)

    # -- the first solid, for problems with one ------------------------------------------
    u = _first("u", "Total displacement of the first solid.")
    ps = _first("ps", "Total pressure of the first solid.")
    lam = _first("lam", "Multipliers of the first solid.")
    W = _first("W", "Displacement space of the first solid.")
    R = _first("R", "Pressure space of the first solid.")
    solid_mesh = _first("mesh", "Mesh of the first solid.")
    multipliers = _first("multipliers", "Multiplier points of the first solid.")
    mu = _first("mu", "Shear modulus of the first solid.")

    @property
    def factorisations(self) -> int:
        """Factorisations so far (with the fluid's of the Schur path)."""
        return self.linear.factorisations + self._fluid_factorisations

    @property
    def krylov_iterations(self) -> int:
        """Krylov iterations so far."""
        return self.linear.krylov_iterations

    @property
    def ksp(self) -> PETSc.KSP:
        """The linear solver (its PC holds the factorisation)."""
        return self.linear.ksp

    # -- sizes -------------------------------------------------------------------------
    def dofs(self) -> dict[str, int]:
        """Global number of unknowns per field (solid fields summed over solids), and in all."""
        d = {
            "fluid_velocity": assembly.layout(self.V)[1],
            "fluid_pressure": assembly.layout(self.Q)[1],
        }
        for s in self.solids:
            for k, n in s.dofs().items():
                d[k] = d.get(k, 0) + n
        d["total"] = self.linear.layout.size[1]
        return d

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

    def _shift_frame(self, steady: bool) -> None:
        """An all-periodic fluid: give the velocity its declared mean (a rigid shift of all).

        The fluid pins one node for the solve (:meth:`FluidBody.fix_mean`);
        the constant it adds to ``v`` is added to the free solids' velocity
        too (their increments ``du`` by ``c dt``): the shifted state solves the
        same system.
        """
        c = self.fluid.fix_mean(self.v)
        if c is None:
            return
        if steady and self.solids:
            raise SolverError(
                "a fluid with a declared mean velocity (a bi-periodic frame) and solids has no "
                "steady mode: run in time"
            )
        self.v.x.scatter_forward()
        for s in self.solids:
            if s.spec.pinned is None:
                bs = s.W.dofmap.index_map_bs
                s.du.x.array.reshape(-1, bs)[:] -= c * s.dt
                s.du.x.scatter_forward()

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
        fluid (:meth:`FluidBody.wrap_points`), where the velocity differs by
        the pairs' jumps ``J``: ``v(x) = v(image) + J``, so the constraint row
        ``N_f^T v - ...`` gets ``-J`` on its right-hand side.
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

    # -- one solve ---------------------------------------------------------------------
    def solve(self, steady: bool, guess_ratio: float = 0.0) -> None:
        """Assemble and solve the system at the current configuration.

        The solution goes to ``v, p`` and each solid's ``du, dps, lam`` (in
        steady mode ``du, dps`` hold the total displacement and pressure).

        Args:
            steady: Solve the steady system (constraint ``N_f^T v = 0``).
            guess_ratio: Krylov strategies start from the last solution plus
                the next change predicted from the last ones; with only one
                change known, this ratio (of the last two changes) times it.

        Raises:
            SolverError: If the factorisation fails or the solution is not finite.

        Note:
            Collective.
        """
        if self.schur is not None and not steady:
            from fsi_dlm.engine.schur import SchurSizeError

            try:
                return self._solve_schur()
            except SchurSizeError as e:  # the Krylov path from here on
                if self.comm.rank == 0:
                    logger.info("Schur path given up: %s", e)
                self.schur.destroy()
                self.schur = None
        lin = self.linear
        lin.set_fixed(self._key(steady), self._fixed_blocks(steady))
        nonlinear = [(i, s) for i, s in enumerate(self.solids) if s.nonlinear is not None]
        self._start_newton(nonlinear, steady)
        base_rtol, rtol, close = lin.rtol, lin.rtol, False
        for iterate in range(NEWTON_MAX_ITERATIONS):
            self._assemble_iterate(nonlinear, steady)
            previous = lin.x.copy() if nonlinear else None
            if nonlinear:  # inexact Newton: loose first solves, the last one to the loop's rtol
                loose = NEWTON_KRYLOV_RTOL ** (iterate + 1)
                # (1e-3 ** 4 is 1.0000000000000002e-12: compare with a margin, or the solve
                # that reaches the loop's 1e-12 would not count as one)
                rtol = base_rtol if close or loose <= base_rtol * (1 + 1e-9) else loose
                lin.ksp.setTolerances(rtol=rtol)
            reason = lin.solve(guess_ratio, extrapolate=iterate == 0)
            if reason < 0:
                raise SolverError(lin.failure(reason))
            lin.layout.from_flat(lin.x, self._unknowns)
            for f in self._functions:
                f.x.scatter_forward()
            self.fluid.expand(self.v)  # v = P v_r + g with periodic parts
            self._shift_frame(steady)
            if not np.isfinite(lin.x.norm()):
                raise SolverError(
                    "the solution contains NaN or Inf: the system is (nearly) singular or a "
                    "parameter is extreme; check E, eta, dt and the mesh sizes"
                )
            if not nonlinear:
                return
            previous.axpy(-1.0, lin.x)
            change, size = previous.norm(), lin.x.norm()
            previous.destroy()
            self.newton_iterations += 1
            if change <= NEWTON_RTOL * size and rtol <= base_rtol:
                break  # converged, and solved to the loop's tolerance
            close = change <= NEWTON_RTOL * size
        else:
            raise SolverError(
                f"Newton's method did not converge in {NEWTON_MAX_ITERATIONS} iterations (last "
                f"relative change {change / size:.2e}): the step is too large for the solid's "
                "deformation; use a smaller --dt"
            )
        if not steady:
            self._keep_increments(nonlinear)
        self._check_inverted(nonlinear, steady)

    def _start_newton(self, nonlinear: list, steady: bool) -> None:
        """Begin the nonlinear solids' Newton iteration of a step.

        In physical time it starts from the last step's increments scaled to this
        step (they predict the disks' rotation; from zero a step takes one more
        iterate and twice the Krylov iterations). A resumed run's first step starts
        from zero: the same converged step to round-off (4.5e-14 in theta,
        shear-particle 24x12).
        """
        last = None if steady else self._last_increments
        for i, s in nonlinear:
            s.nonlinear.start(steady)
            if last is not None and i in last[1]:
                s.du.x.array[:] = last[1][i] * (s.dt / last[0])

    def _keep_increments(self, nonlinear: list) -> None:
        """The converged step's solid increments, the next step's start (:meth:`_start_newton`)."""
        if nonlinear:
            self._last_increments = (
                self.solids[0].dt,
                {i: s.du.x.array.copy() for i, s in nonlinear},
            )

    def _assemble_iterate(self, nonlinear: list, steady: bool) -> None:
        """The nonlinear solids' tangents at the current iterate, and the right-hand side."""
        lin = self.linear
        with self.timings.phase("assembly"):
            for i, s in nonlinear:
                s.nonlinear.iterate(steady)
                ub, qb, _ = self._block(i)
                group = f"solid{i}"
                lin.set_coupling(group, s.nonlinear.parts(ub, qb), group not in lin.groups)
            self._rhs(steady, lin.b)

    def _check_inverted(self, nonlinear: list, steady: bool) -> None:
        """Raise :class:`SolverError` where a converged solid has an inverted element."""
        for _, s in nonlinear:
            s.nonlinear.iterate(steady)  # at the converged iterate: its det F
            if (jmin := s.nonlinear.min_det()) <= 0.0:
                raise SolverError(
                    f"solid {s.name!r}: an element is inverted (det F = {jmin:.3e} at a Gauss "
                    "point); use a smaller --dt or a finer fluid mesh"
                )

    # -- physical time: the Schur complement on the solids' unknowns -------------------
    def enable_schur(self) -> bool:
        """Solve the physical-time steps by :class:`fsi_dlm.engine.schur.FluidSchur`, where eligible.

        Returns:
            Whether it is used (:func:`fsi_dlm.engine.schur.eligible`, and a symmetric fluid block).

        Note:
            Collective.
        """
        from fsi_dlm.engine import schur

        if self.schur is None and schur.eligible(self):
            try:
                self.schur = schur.FluidSchur(self)
                self._fluid_factorisations += 1
            except ValueError as e:
                if self.comm.rank == 0:
                    logger.info("Schur path not used: %s", e)
        return self.schur is not None

    def _solve_schur(self) -> None:
        """One physical-time step by Newton's method on the Schur complement (exact solves).

        As :meth:`solve`, with each linear solve exact: the solids' unknowns from
        the Schur complement, the fluid once at the end. Newton stops when the
        solids' unknowns (displacement, pressure, multipliers) change by less than
        ``NEWTON_RTOL`` relative to their size.

        Note:
            Collective.
        """
        lin, sc = self.linear, self.schur
        lin.set_fixed(self._key(False), self._fixed_blocks(False))
        nonlinear = [(i, s) for i, s in enumerate(self.solids) if s.nonlinear is not None]
        self._start_newton(nonlinear, False)
        sc.begin()
        solid_functions = [f for s in self.solids for f in s.unknowns()]
        previous = None
        for _ in range(NEWTON_MAX_ITERATIONS):
            self._assemble_iterate(nonlinear, False)
            groups = {g: lin.coupling_parts(g) for g in lin.groups}
            sol = sc.solids(groups, lin.b)
            if not np.all(np.isfinite(sol)):
                raise SolverError(
                    "the solution contains NaN or Inf: the system is (nearly) singular or a "
                    "parameter is extreme; check E, eta, dt and the mesh sizes"
                )
            if not nonlinear:
                break
            self.newton_iterations += 1
            sc.into_solids(sol, lin.x)
            lin.layout.from_flat(lin.x, self._unknowns)
            for f in solid_functions:
                f.x.scatter_forward()
            if previous is not None:
                change, size = np.linalg.norm(sol - previous), np.linalg.norm(sol)
                logger.debug("Newton (Schur): relative change %.3e", change / size)
                if change <= NEWTON_RTOL * size:
                    break
            previous = sol
        else:
            raise SolverError(
                f"Newton's method did not converge in {NEWTON_MAX_ITERATIONS} iterations (last "
                f"relative change {change / size:.2e}): the step is too large for the solid's "
                "deformation; use a smaller --dt"
            )
        sc.fluid(groups, lin.b, sol, lin.x)
        self._keep_increments(nonlinear)
        lin.layout.from_flat(lin.x, self._unknowns)
        for f in self._functions:
            f.x.scatter_forward()
        if not np.isfinite(lin.x.norm()):
            raise SolverError(
                "the solution contains NaN or Inf: the system is (nearly) singular or a "
                "parameter is extreme; check E, eta, dt and the mesh sizes"
            )
        self._check_inverted(nonlinear, False)

    def _key(self, steady: bool) -> tuple:
        """What the fixed blocks depend on: the mode and the time step."""
        return (steady, self.solids[0].dt if self.solids else None, self.fluid.version)

    def set_dt(self, dt: float) -> None:
        """Change the time step (the ``-N_s^T / dt`` blocks; the fixed matrix is rebuilt)."""
        for s in self.solids:
            s.set_dt(dt)

    def direct_solve_seconds(self) -> tuple[float, float]:
        """Time one fresh MUMPS factorisation and one solve of the current system.

        Returns:
            ``(factorisation_s, solve_s)``, the maximum over processes.

        Note:
            Collective.
        """
        steady = self.params.steady
        self.linear.set_fixed(self._key(steady), self._fixed_blocks(steady))
        self._rhs(steady, self.linear.b)
        return self.linear.direct_solve_seconds()

    # -- the loops ---------------------------------------------------------------------
    def run(
        self,
        on_step: Callable[["DLMSolver", int, float], None] | None = None,
        state: dict | None = None,
        stop: Callable[["DLMSolver"], str | None] | None = None,
    ) -> Result:
        """Run the problem: pseudo-time to convergence (or the steady passes), or to ``t_end``.

        Args:
            on_step: Called after every step with ``(solver, step, tc)``.
            stop: In physical time, called after ``on_step``: a reason (words)
                ends the run early as converged (a steady state reached).
            state: Loop state from a checkpoint (``step``, ``tc``, ``ref_norm``,
                ``t``, ``dt``) to continue from; the totals must already be loaded.

        Returns:
            The outcome; on failure ``converged`` is False and ``reason`` says why.

        Note:
            Collective.
        """
        from fsi_dlm.engine import loops

        if self.params.t_end is not None:
            return loops.physical_time(self, on_step, state, stop)
        return loops.pseudo_time(self, on_step, state)

    def close(self) -> None:
        """Free this solver's PETSc objects now; the solver is unusable afterwards.

        Note:
            Collective. See :mod:`fsi_dlm.petsc_garbage` for why this is needed.
        """
        from fsi_dlm.petsc_garbage import cleanup

        meshes = [self.fluid.mesh, *(b.mesh for b in self.solids)]
        self.__dict__.clear()
        cleanup(meshes)
