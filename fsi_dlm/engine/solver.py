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

The class is put together from two parts:
:class:`fsi_dlm.engine.step_system.StepSystem` (the blocks, coupling and
right-hand side at the current configuration) and
:class:`fsi_dlm.engine.newton.NewtonSolve` (one solve: Newton's method over
the Krylov or the Schur path); this module holds the set-up, the sizes, the
time step and the entry to the loops (:mod:`fsi_dlm.engine.loops`).
"""

from collections.abc import Callable

from mpi4py import MPI
from petsc4py import PETSc

from dolfinx import fem
from fsi_dlm.engine.linear_system import BlockSystem
from fsi_dlm.engine.newton import NewtonSolve
from fsi_dlm.engine.result import Result, SolverError
from fsi_dlm.engine.solver_options import SOLVER_OPTIONS, scoped_options
from fsi_dlm.engine.step_system import StepSystem
from fsi_dlm.fem import assembly
from fsi_dlm.fem.coupling import owned_cell_tree
from fsi_dlm.physics.fluid import FluidBody
from fsi_dlm.physics.solid import SolidBody
from fsi_dlm.spec import problem
from fsi_dlm.timing import Timings

__all__ = [
    "SOLVER_OPTIONS",
    "DLMSolver",
    "Result",
    "SolverError",
    "scoped_options",
]


def _first(name: str, doc: str) -> property:
    """A read-only attribute of the first solid (problems with one solid read like the paper's)."""
    return property(lambda self: getattr(self.solids[0], name), doc=doc)


class DLMSolver(StepSystem, NewtonSolve):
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
        #: the coupling triplets of the lifting at the current points (``_add_lifting``)
        self._lifting: list | None = None
        self.checked_collocation = False
        self.newton_iterations = 0
        self.schur = None  # a fsi_dlm.engine.schur.FluidSchur in physical time, where eligible
        self._fluid_factorisations = 0  # the Schur path's
        self.schur_solves = 0  # the Schur path's linear solves (one per Newton iterate)
        self._last_increments = None  # (dt, {solid: du}) of the last physical-time step
        #: The Oldroyd-B polymer stress (:class:`fsi_dlm.physics.polymer.PolymerStress`) of a
        #: problem run with ``fluid_model = oldroyd-b``, else None (Newtonian).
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
    def linear_solves(self) -> int:
        """Linear solves so far: of the whole system, and on the Schur path."""
        return self.linear.solves + self.schur_solves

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
