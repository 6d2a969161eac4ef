# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Oldroyd-B polymer stress for the DLM/FD engine (first, staggered implementation).

A :class:`PolymerStress` lives on the engine's fluid mesh, over the whole domain
(the fictitious fluid inside the solids included, see docs/viscoelastic-record.md,
"Design: Oldroyd-B in the DLM/FD engine").
It holds the polymer stress ``tau`` (continuous Q1, symmetric) and ``G``, the
L2 projection of ``grad v`` into continuous Q1 (DEVSS-G). Attached to a
:class:`fsi_dlm.engine.solver.DLMSolver` (``solver.polymer``), it is updated from the
engine's last velocity before each right-hand side is assembled, and adds the
load ``(div(tau - eta_p (G + G^T)), w)`` to the fluid's momentum rows; the
engine's Stokes block keeps the viscosity ``eta = eta_s + eta_p`` (DEVSS with
``alpha = eta_p``). The forms are :mod:`fsi_dlm.forms.polymer`.

Staggered: each solve sees the polymer stress of the previous velocity, so a
run converges to the coupled steady state as a fixed point (the loops'
criterion does not yet include the change of ``tau``). At ``Wi = 0`` the load
vanishes to round-off and the run is the Newtonian one of viscosity ``eta``.
Every problem has the options ``--fluid-model {newtonian,oldroyd-b}``,
``--wi``, ``--beta`` (:func:`parameters`): :func:`fsi_dlm.problems.load` adds
them to a problem's ``PARAMETERS`` (:func:`with_fluid_model`) unless it
declares them itself (to change their defaults, as ``confined-cylinder``
does), and :meth:`fsi_dlm.problems.parameters.Parameters.validate` checks them
(:func:`validate`). A problem gives the scales of its Weissenberg number by
defining ``viscoelastic_scales(p) -> (U, L)``, ``Wi = lambda U / L``
(required for ``wi > 0``); the engine then attaches the polymer
(:func:`attach`). The fluid's ``eta`` is the total viscosity ``eta_s + eta_p``,
``beta = eta_s / eta``. Steady and pseudo-time runs solve the steady
constitutive equation at each pass; in physical time (``t_end``: the free
particles) each time step is a backward-Euler step of the time-dependent
equation from the stress of the last step (:meth:`PolymerStress.begin_step`,
called by :func:`fsi_dlm.engine.loops.physical_time`), starting from ``tau = 0`` (a
fluid at rest); such a run cannot be resumed from a checkpoint (exit 2).
After each update the conformation ``c = I + (lambda / eta_p) tau`` is checked
for positive definiteness (:class:`fsi_dlm.physics.conformation.ConformationMonitor`,
labelled with the loop's pass, step or time, :meth:`PolymerStress.set_when`),
and the relative change of ``tau`` is kept (:attr:`PolymerStress.changes`);
:func:`fsi_dlm.simulation.summary.polymer_summary` puts both into ``summary.json``.
"""

import math

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem
from fsi_dlm.errors import ConfigError
from fsi_dlm.forms.polymer import gradient_projection, polymer_load, polymer_stress
from fsi_dlm.physics.conformation import ConformationMonitor, inside_solids
from fsi_dlm.spec.params import Param

__all__ = [
    "MODELS",
    "NAMES",
    "PolymerStress",
    "attach",
    "parameters",
    "relaxation_time",
    "validate",
    "with_fluid_model",
]

#: The fluid models.
MODELS = ("newtonian", "oldroyd-b")


def parameters(model: str = "newtonian", beta: float = 0.59) -> list[Param]:
    """The options ``--fluid-model``, ``--wi``, ``--beta`` of a problem that offers Oldroyd-B.

    Args:
        model: The problem's default fluid model.
        beta: Its default viscosity ratio.
    """
    return [
        Param("fluid_model", model, "fluid model", kind="choice", choices=MODELS),
        Param("wi", 0.0, "Weissenberg number Wi = lambda U / L (>= 0; oldroyd-b)", kind="float"),
        Param("beta", beta, "viscosity ratio eta_s / eta, in (0, 1] (oldroyd-b)"),
    ]


#: The names of the fluid model's parameters (:func:`parameters`).
NAMES = ("fluid_model", "wi", "beta")


def with_fluid_model(params: list[Param], problem: str = "") -> list[Param]:
    """A problem's parameters with the fluid model's (:func:`parameters`) added if absent.

    Args:
        params: The problem module's ``PARAMETERS``.
        problem: Its name, for the error message.

    Raises:
        ConfigError: The problem declares some of :data:`NAMES` but not all: a
            parameter of its own would clash with the fluid model's.
    """
    names = {q.name for q in params}
    if names.isdisjoint(NAMES):
        return [*params, *parameters()]
    if not names.issuperset(NAMES):
        clash = next(n for n in NAMES if n in names)
        raise ConfigError(
            f"problem {problem!r}: its parameter {clash!r} has the name of a fluid-model option; "
            f"declare all of {', '.join(NAMES)} (fsi_dlm.physics.polymer.parameters) or rename it"
        )
    return list(params)


def validate(p) -> None:
    """``wi >= 0``, ``0 < beta <= 1``, ``wi > 0`` only with ``oldroyd-b`` and Wi's scales.

    Raises:
        ConfigError: Naming the bad value.
    """
    if not (math.isfinite(p.wi) and p.wi >= 0.0):
        raise ConfigError(f"wi = {p.wi!r}: must be at least 0 (Wi = lambda U / L)")
    if not (0.0 < p.beta <= 1.0):
        raise ConfigError(f"beta = {p.beta!r}: must be in (0, 1] (eta_s / eta)")
    if p.wi > 0.0 and p.fluid_model != "oldroyd-b":
        raise ConfigError(f"wi = {p.wi!r}: the fluid is newtonian; give fluid_model = oldroyd-b")
    if p.wi > 0.0 and not hasattr(p.module(), "viscoelastic_scales"):
        raise ConfigError(
            f"wi = {p.wi!r}: problem {p.problem!r} defines no viscoelastic_scales(p) (the U "
            "and L of Wi = lambda U / L); only wi = 0 (lambda = 0)"
        )


def relaxation_time(p) -> float:
    """``lambda = Wi L / U`` with the problem's ``viscoelastic_scales(p) = (U, L)`` (0 at Wi 0)."""
    if p.wi == 0.0:
        return 0.0
    U, L = p.module().viscoelastic_scales(p)
    return p.wi * L / U


def attach(solver, params) -> "PolymerStress | None":
    """The polymer stress of an Oldroyd-B run (``fluid_model = oldroyd-b``), else None.

    In physical time (``t_end``) the stress starts at zero (a fluid at rest) and
    each step is a backward-Euler step of the constitutive equation
    (:meth:`PolymerStress.begin_step`, called by :func:`fsi_dlm.engine.loops.physical_time`);
    steady and pseudo-time runs solve the steady equation at each pass.
    """
    try:
        model = params.fluid_model
    except AttributeError:
        return None  # parameters of a module not loaded by fsi_dlm.problems.load: Newtonian
    if model != "oldroyd-b":
        return None
    eta = float(solver.eta.value)
    transient = params.t_end is not None
    poly = PolymerStress(
        solver.v,
        solver.bcs_f,
        (1.0 - params.beta) * eta,
        relaxation_time(params),
        relaxation=1.0 if transient else under_relaxation(params.wi),
        transient=transient,
    )
    poly.wi = float(params.wi)
    if solver.solids:  # the least eigenvalue outside the solids (their undeformed meshes) too
        poly.monitor.inside = inside_solids(poly.tau, [b.mesh for b in solver.solids])
    return poly


#: Above this Weissenberg number the staggered update of ``tau`` is under-relaxed.
WI_RELAX = 0.3


def under_relaxation(wi: float) -> float:
    """``omega`` of the update ``tau <- tau + omega (tau_new - tau)``: ``min(1, 0.3 / Wi)``.

    Measured on the confined cylinder (D_V, default mesh, steady passes): the
    plain update (``omega = 1``) converges at Wi = 0.3 (13 passes) and diverges at
    Wi = 0.6; ``omega = 0.5`` converges there (37 passes to ``tol`` 1e-6). 1 at
    ``Wi <= 0.3``, so that Wi = 0 stays exactly the Newtonian run.
    """
    return 1.0 if wi <= WI_RELAX else WI_RELAX / wi


def _lu(comm, A: PETSc.Mat) -> PETSc.KSP:
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType("mumps")
    return ksp


class PolymerStress:
    """The Oldroyd-B polymer stress driven by a velocity field (staggered).

    Args:
        v: The engine's fluid velocity (vector Q2 on the fluid mesh); read at
            each :meth:`update`.
        bcs: The fluid velocity's Dirichlet conditions (their rows get no load).
        eta_p: Polymer viscosity.
        lam: Relaxation time.
        relaxation: Under-relaxation ``omega`` of each update after the first,
            ``tau <- tau + omega (tau_new - tau)`` (1: none).
        transient: Physical time: each update is a backward-Euler step from
            :attr:`tau_old` over :attr:`dt` (:meth:`begin_step`, :meth:`set_dt`),
            not the steady equation.

    Attributes:
        tau: Polymer stress (symmetric tensor Q1).
        G: Projection of ``grad v`` (tensor Q1).
        updates: Number of updates so far.
        changes: ``|tau_new - tau_old| / |tau_new|`` of each update.
        monitor: The conformation check after each update.

    Note:
        Collective.
    """

    def __init__(
        self,
        v: fem.Function,
        bcs,
        eta_p: float,
        lam: float,
        relaxation: float = 1.0,
        transient: bool = False,
    ):
        msh = v.function_space.mesh
        self.relaxation = relaxation
        self.comm = msh.comm
        self.v, self.bcs = v, bcs
        cell, gdim = msh.basix_cell(), msh.geometry.dim
        sym = basix.ufl.element("Lagrange", cell, 1, shape=(gdim, gdim), symmetry=True)
        full = basix.ufl.element("Lagrange", cell, 1, shape=(gdim, gdim))
        self.T, self.Gs = fem.functionspace(msh, sym), fem.functionspace(msh, full)
        self.tau = fem.Function(self.T, name="polymer_stress")
        self.G = fem.Function(self.Gs, name="velocity_gradient")
        self.eta_p = fem.Constant(msh, default_scalar_type(eta_p))
        self.lam = fem.Constant(msh, default_scalar_type(lam))
        self.updates = 0
        #: ``|tau_new - tau_old| / |tau_new|`` of each update (the first: from zero).
        self.changes: list[float] = []
        #: The Weissenberg number of the run (for the records; set by :func:`attach`).
        self.wi: float | None = None
        #: The step of the next updates, for the conformation check's records (set by
        #: the loops: ``{"pass": k}``, ``{"step": k}`` or ``{"t": t}``; with ``Wi``).
        self.when: dict = {}
        #: Positive-definiteness of ``c = I + (lambda / eta_p) tau`` after each update.
        self.monitor = ConformationMonitor(self.comm, "DLM/FD polymer")
        h = fem.Function(fem.functionspace(msh, ("DG", 0)), name="h")
        tdim = msh.topology.dim
        h.x.array[:] = msh.h(tdim, np.arange(h.x.array.size, dtype=np.int32))
        aG, LG = gradient_projection(ufl.TrialFunction(self.Gs), ufl.TestFunction(self.Gs), v)
        self.tau_old = fem.Function(self.T, name="polymer_stress_old") if transient else None
        self.dt = fem.Constant(msh, default_scalar_type(1.0))
        aT, LT = polymer_stress(
            ufl.TrialFunction(self.T),
            ufl.TestFunction(self.T),
            v,
            self.G,
            self.lam,
            self.eta_p,
            h,
            tau_old=self.tau_old,
            dt=self.dt if transient else None,
        )
        self._aG, self._LG = fem.form(aG), fem.form(LG)
        self._aT, self._LT = fem.form(aT), fem.form(LT)
        self._load = fem.form(
            polymer_load(self.tau, self.G, self.eta_p, ufl.TestFunction(v.function_space))
        )
        self._AG = dolfinx.fem.petsc.assemble_matrix(self._aG)
        self._AG.assemble()
        self._kspG = _lu(self.comm, self._AG)
        self._AT = dolfinx.fem.petsc.create_matrix(self._aT)
        self._kspT = _lu(self.comm, self._AT)
        self._bG = dolfinx.fem.petsc.create_vector(self.Gs)
        self._bT = dolfinx.fem.petsc.create_vector(self.T)
        self._bv = dolfinx.fem.petsc.create_vector(v.function_space)
        self._out = self._bv.duplicate()

    def _rhs(self, b: PETSc.Vec, form) -> None:
        with b.localForm() as loc:
            loc.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)

    def update(self) -> None:
        """``G`` and then ``tau`` from the current velocity (under-relaxed, see ``relaxation``)."""
        self._rhs(self._bG, self._LG)
        self._kspG.solve(self._bG, self.G.x.petsc_vec)
        self.G.x.scatter_forward()
        self._AT.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(self._AT, self._aT)
        self._AT.assemble()
        self._kspT.setOperators(self._AT)
        self._rhs(self._bT, self._LT)
        old = self.tau.x.array.copy()
        self._kspT.solve(self._bT, self.tau.x.petsc_vec)
        self.tau.x.scatter_forward()
        if self.updates and self.relaxation != 1.0:  # under-relaxed (ghosts too: same everywhere)
            self.tau.x.array[:] = old + self.relaxation * (self.tau.x.array - old)
        self.changes.append(self._change(old))
        self.updates += 1
        self.monitor.check(self.tau, float(self.lam.value), float(self.eta_p.value), self.when)

    def _change(self, old) -> float:
        """``|tau - old| / |tau|`` over the owned DOFs (0 for a zero stress)."""
        n = self.T.dofmap.index_map.size_local * self.T.dofmap.index_map_bs
        new = self.tau.x.array[:n]
        d2 = self.comm.allreduce(float(np.sum((new - old[:n]) ** 2)), op=MPI.SUM)
        t2 = self.comm.allreduce(float(np.sum(new**2)), op=MPI.SUM)
        return math.sqrt(d2 / t2) if t2 > 0.0 else math.sqrt(d2)

    def set_when(self, **when) -> None:
        """The step of the next updates (``pass``, ``step`` or ``t``; ``Wi`` added): records."""
        self.when = when | ({"Wi": self.wi} if self.wi is not None else {})

    def record(self) -> dict:
        """``summary.json``'s ``conformation`` (:meth:`ConformationMonitor.as_dict`)."""
        return self.monitor.as_dict()

    def begin_step(self) -> None:
        """Physical time: the current ``tau`` becomes ``tau_old``, the start of the next step."""
        if self.tau_old is not None:
            self.tau_old.x.array[:] = self.tau.x.array

    def set_dt(self, dt: float) -> None:
        """Physical time: the step of the next updates."""
        self.dt.value = dt

    def load(self, b_v: PETSc.Vec) -> PETSc.Vec:
        """``b_v`` plus the polymer load (zero on the Dirichlet rows); a vector of this object."""
        self._rhs(self._bv, self._load)
        dolfinx.fem.petsc.set_bc(self._bv, self.bcs, alpha=0.0)
        b_v.copy(self._out)
        self._out.axpy(1.0, self._bv)
        return self._out

    def destroy(self) -> None:
        """Free the PETSc objects."""
        for obj in (self._kspG, self._kspT, self._AG, self._AT, self._bG, self._bT, self._bv):
            obj.destroy()
        self._out.destroy()
