# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""One solve of a DLM/FD step: Newton's method over the linear solves, by either path.

:class:`NewtonSolve` is the part of :class:`fsi_dlm.engine.solver.DLMSolver`
that solves the system at the current configuration (:meth:`NewtonSolve.solve`):
one linear solve with Hookean solids, Newton's iterations with neo-Hookean
ones (inexact: loose Krylov tolerances first, ``NEWTON_KRYLOV_RTOL ** k``).
The linear solves are the monolithic system's
(:class:`fsi_dlm.engine.linear_system.BlockSystem`: MUMPS, or FGMRES
preconditioned by an earlier factorisation) or, in physical time where
eligible, the Schur complement's on the solids' unknowns
(:class:`fsi_dlm.engine.schur.FluidSchur`: exact, the fluid factorised once).
In physical time Newton starts from the last step's increments.
"""

import logging

import numpy as np

from fsi_dlm.engine.result import SolverError

__all__ = ["NEWTON_KRYLOV_RTOL", "NEWTON_MAX_ITERATIONS", "NEWTON_RTOL", "NewtonSolve"]

#: The solver's log (its messages keep the name of :mod:`fsi_dlm.engine.solver`).
logger = logging.getLogger("fsi_dlm.engine.solver")

#: Newton's method within a step (neo-Hookean solids): at most this many iterations,
#: until the solution changes by less than ``NEWTON_RTOL`` relative to its size.
NEWTON_MAX_ITERATIONS = 25
NEWTON_RTOL = 1e-9
#: Krylov tolerance of Newton's k-th linear solve: ``NEWTON_KRYLOV_RTOL ** k``, down to the
#: loop's tolerance (inexact Newton: the early updates need not be exact).
NEWTON_KRYLOV_RTOL = 1e-3


class NewtonSolve:
    """One solve of :class:`fsi_dlm.engine.solver.DLMSolver`: Newton over the Krylov or Schur path.

    Uses the solver's blocks and right-hand side
    (:class:`fsi_dlm.engine.step_system.StepSystem`), its ``linear`` block
    system and ``schur`` path, its unknowns and solids, and keeps the Newton
    state (``newton_iterations``, ``_last_increments``,
    ``_fluid_factorisations``).
    """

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
        """Solve the physical-time steps by the Schur path, where eligible.

        The path is a :class:`fsi_dlm.engine.schur.FluidSchur`.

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
            self.schur_solves += 1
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

    def _shift_frame(self, steady: bool) -> None:
        """An all-periodic fluid: give the velocity its declared mean (a rigid shift of all).

        The fluid pins one node for the solve
        (:meth:`fsi_dlm.physics.fluid.FluidBody.fix_mean`); the constant it adds
        to ``v`` is added to the free solids' velocity too (their increments
        ``du`` by ``c dt``): the shifted state solves the same system.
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
