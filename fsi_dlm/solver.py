# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The DLM/FD solver: set-up, pseudo-time loop (section 4.3) and steady mode.

Pseudo-time (the paper's algorithm, sections 4.2-4.3, eqs. 9 and 26-30): at each step the
unknowns are the fluid velocity and pressure, the solid displacement and
pressure *increments* and the multipliers; the constraint row is
``N_f^T v = u_inc / dt`` at the current multiplier points and the solid row
carries the accumulated stress as a prestress. After the solve the increment
is added to the total, the multiplier points (and Gauss points) move with it
and the coupling is rebuilt. Stop at ``t_c = |u_inc| / |u_inc^0| <= tol``.

Steady mode solves the same fixed point directly: constraint ``N_f^T v = 0``,
solid unknown the total displacement, then a few fixed-point passes that move
the points to the deformed configuration until the displacement changes by
less than ``tol`` (relative).
"""

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem
from dolfinx import mesh as dmesh
from fsi_dlm import assembly
from fsi_dlm.config import Parameters
from fsi_dlm.coupling import (
    COO,
    CollocationError,
    MultiplierPoints,
    PointLocator,
    SolidQuadrature,
    collocation_coo,
    fluid_stress_coo,
    owned_cell_tree,
)
from fsi_dlm.forms import elasticity_blocks, inlet_traction, prestress, stokes_blocks
from fsi_dlm.mesh import INLET, WALL, create_fluid_mesh, create_solid_mesh
from fsi_dlm.timing import Timings

__all__ = [
    "SOLVER_OPTIONS",
    "DLMSolver",
    "Result",
    "SolverError",
    "krylov_rtol",
    "scoped_options",
]

logger = logging.getLogger(__name__)

# ICNTL(7) = 6: QAMD ordering. The default (METIS here) spends most of a
# factorisation in the analysis on these 2D meshes; QAMD cut the whole run by
# 20-30 % at F(200x200) and F(400x400) (benchmarks/README.md). ICNTL(14) = 100:
# twice MUMPS' estimated work space; with the default 20 %, F(90x90)/S(9x45)
# on 2 processes failed with INFOG(1) = -9.
_MUMPS = {
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
    "mat_mumps_icntl_7": 6,
    "mat_mumps_icntl_14": 100,
}
_KRYLOV = {"ksp_type": "fgmres", "ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 60}

#: PETSc options (prefix ``fsi_dlm_``) of each linear-solver strategy (``Parameters.solver``).
SOLVER_OPTIONS: dict[str, dict[str, object]] = {
    # a fresh MUMPS LU factorisation for every solve
    "lu": {"ksp_type": "preonly", **_MUMPS},
    # an earlier LU factorisation preconditions FGMRES; refactorise when it stops helping
    "reuse": {**_KRYLOV, **_MUMPS},
    # as "reuse", with MUMPS block low-rank compression (less memory and time on big meshes)
    "blr": {**_KRYLOV, **_MUMPS, "mat_mumps_icntl_35": 1, "mat_mumps_cntl_7": 1e-6},
}


@contextlib.contextmanager
def scoped_options(prefix: str, options: dict[str, object]) -> Iterator[None]:
    """Put ``options`` (under ``prefix``) in PETSc's global database for the enclosed block.

    The database is process-wide: options left in it would leak into every
    later solver of the same process (a test suite, a study). Options the
    user already set (``PETSC_OPTIONS``, the command line) win and are kept.
    """
    db = PETSc.Options()
    added = []
    for key, value in options.items():
        name = prefix + key
        if not db.hasName(name):
            db[name] = value
            added.append(name)
    try:
        yield
    finally:
        for name in added:
            db.delValue(name)


def krylov_rtol(tc: float) -> float:
    """Krylov tolerance of a pseudo-time step (or steady pass), from the previous t_c.

    The pseudo-time iteration corrects itself: the system of a step depends
    only on the accumulated displacement and pressure (prestress, geometry),
    so an inexact increment moves the path, not the fixed point. The solve
    need only be accurate relative to the increment, which shrinks like t_c:
    ``rtol = 1e-5 t_c``, within [1e-10, 1e-3]. A perturbation made at any step
    has decayed like t_c by the last one, so two runs that differ in their
    Krylov paths (say, one resumed from a checkpoint with a fresh
    factorisation) end within about ``1e-5 tol`` times the number of steps of
    each other. Measured with the extrapolated initial guess of
    :meth:`DLMSolver.solve`, dt = 1e-3, against refactorising every step:
    F(50x50)/S(5x25) 33 Krylov iterations in 28 steps (46 with ``1e-6 t_c``),
    profile within 6e-12; F(100x100)/S(10x50) 37, 7e-12; F(200x200)/S(20x100)
    44, 9e-12. Steady passes use the same rule (F(50x50): 7 iterations in 3
    passes, within 1.2e-10 of refactorising every pass).
    """
    return float(np.clip(1e-5 * tc, 1e-10, 1e-3))


#: Krylov iterations above which ``reuse``/``blr`` refactorise (if that solve also
#: took longer than the factorisation).
REFACTOR_ITERATIONS = 12


#: Number of earlier changes the initial guess of a Krylov solve is predicted from.
GUESS_CHANGES = 2


def _same_indices(old: tuple | None, new: tuple) -> bool:
    """Whether two ``(rows, cols)`` triplet index pairs are the same (on this process)."""
    return old is not None and (
        old is new or (np.array_equal(old[0], new[0]) and np.array_equal(old[1], new[1]))
    )


class SolverError(RuntimeError):
    """A numerical failure, described in words (``reason``) with what to change."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass
class Result:
    """Outcome of :meth:`DLMSolver.run`."""

    converged: bool
    steps: int
    tc: list[float] = field(default_factory=list)
    reason: str = ""


class DLMSolver:
    """DLM/FD solver of the channel-bar problem for one parameter set.

    Args:
        params: Validated run parameters.
        comm: Communicator both meshes are distributed over.
        timings: Where to accumulate the time of each phase.
        petsc_options: Extra PETSc options for the solver (prefix ``fsi_dlm_``),
            e.g. ``{"mat_mumps_icntl_4": 2}``.

    Attributes:
        u: Total solid displacement (vector Q1 on the undeformed bar).
        ps: Total solid pressure (P0).
        v: Fluid velocity (vector Q2) of the last solve.
        p: Fluid pressure (P1 discontinuous) of the last solve.
        lam: Multipliers of the last solve, one vector per solid node (zero
            where a node carries none).

    Note:
        Collective.
    """

    prefix = "fsi_dlm_"

    def __init__(
        self,
        params: Parameters,
        comm: MPI.Comm = MPI.COMM_WORLD,
        timings: Timings | None = None,
        petsc_options: dict[str, object] | None = None,
    ):
        self.params = params
        self.comm = comm
        self.timings = timings if timings is not None else Timings()
        t = self.timings
        with t.phase("mesh"):
            self.fluid_mesh, self.facet_tags = create_fluid_mesh(comm, params)
            self.solid_mesh = create_solid_mesh(comm, params)
        fm, sm = self.fluid_mesh, self.solid_mesh
        self.V = fem.functionspace(fm, ("Lagrange", 2, (2,)))
        self.Q = fem.functionspace(fm, basix.ufl.element("DPC", fm.basix_cell(), 1))
        self.W = fem.functionspace(sm, ("Lagrange", 1, (2,)))
        self.R = fem.functionspace(sm, ("DG", 0))

        self.eta = fem.Constant(fm, default_scalar_type(params.eta))
        self.dp = fem.Constant(fm, default_scalar_type(params.dp))
        self.mu = fem.Constant(sm, default_scalar_type(params.mu))

        fdim = fm.topology.dim - 1
        wall = self.facet_tags.find(WALL)
        zero2 = np.zeros(2, dtype=default_scalar_type)
        self.bcs_f = [
            fem.dirichletbc(zero2, fem.locate_dofs_topological(self.V, fdim, wall), self.V)
        ]
        (_, y0), _ = params.bar_box
        base = dmesh.locate_entities_boundary(sm, fdim, lambda x: np.isclose(x[1], y0))
        self.bcs_s = [
            fem.dirichletbc(zero2, fem.locate_dofs_topological(self.W, fdim, base), self.W)
        ]

        self.v, self.p = (
            fem.Function(self.V, name="velocity"),
            fem.Function(self.Q, name="pressure"),
        )
        self.u = fem.Function(self.W, name="displacement")
        self.ps = fem.Function(self.R, name="solid_pressure")
        self.du = fem.Function(self.W, name="displacement_increment")
        self.dps = fem.Function(self.R, name="solid_pressure_increment")
        self.lam = fem.Function(self.W, name="multiplier")
        self._u_zero = fem.Function(self.W)

        with t.phase("forms"):
            ds = ufl.Measure("ds", domain=fm, subdomain_data=self.facet_tags)
            a_vv, a_vp, a_pv = stokes_blocks(self.V, self.Q, self.eta)
            a_uu, a_up, a_pu = elasticity_blocks(self.W, self.R, self.mu)
            self._a = {
                k: fem.form(f)
                for k, f in dict(vv=a_vv, vp=a_vp, pv=a_pv, uu=a_uu, up=a_up, pu=a_pu).items()
            }
            self._L_v = fem.form(inlet_traction(self.V, self.dp, ds(INLET)))
            self._L_u = fem.form(prestress(self.u, self.ps, self.W, self.mu))

        with t.phase("assembly"):
            a, bf, bs = self._a, self.bcs_f, self.bcs_s
            self.K_f = assembly.assemble_block(a["vv"], bf, 1.0)
            self.G_f = assembly.assemble_block(a["vp"], bf)
            self.G_fT = assembly.assemble_block(a["pv"], bf)
            self.K_s = assembly.assemble_block(a["uu"], bs, 1.0)
            self.G_s = assembly.assemble_block(a["up"], bs)
            self.G_sT = assembly.assemble_block(a["pu"], bs)
            self.b_v = dolfinx.fem.petsc.assemble_vector(self._L_v)
            self.b_v.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
            dolfinx.fem.petsc.set_bc(self.b_v, bf)
            self.b_u = assembly.zero_vector(self.W)
            self._zeros = [assembly.zero_vector(V) for V in (self.Q, self.R, self.W)]

        with t.phase("coupling"):
            self.fluid_tree = owned_cell_tree(fm)
            self.multipliers = MultiplierPoints(self.W, params.bar_box, params.distributed)
            self.quadrature = SolidQuadrature(self.W, self.bcs_s) if params.fluid_stress else None
            # the points move a little each step: keep their cells while they stay inside
            self._locators = (
                PointLocator(fm, self.fluid_tree),
                PointLocator(fm, self.fluid_tree),
            )
            mask = self.multipliers.mask.astype(float)
            nW = assembly.layout(self.W)
            own = np.repeat(mask[: self.W.dofmap.index_map.size_local], 2)
            self.N_s = assembly.diagonal_matrix(comm, -own, nW)  # the -N_s block
            self.Z = assembly.diagonal_matrix(comm, 1.0 - own, nW)
            self.N_sT_dt = assembly.diagonal_matrix(comm, -own / params.dt, nW)
        self._unknowns = [f.x.petsc_vec for f in (self.v, self.p, self.du, self.dps, self.lam)]
        self._flat = assembly.FlatLayout(self._unknowns, comm)
        self._coo: dict[str, COO] = {}  # coupling triplets (block numbering) of the last build
        # the coupling blocks (N_f, N_f^T; I, P) in the flat numbering of the system, and
        # their triplet indices on this process (refilled in place while they stay the same)
        self._C: dict[str, PETSc.Mat] = {}
        self._C_index: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._fixed: PETSc.Mat | None = None  # AIJ of every other block, built once
        self._fixed_steady: bool | None = None
        self._fixed_pattern: dict[str, tuple] = {}  # the coupling sparsity it holds
        self._fixed_builds = 0  # how many times it was built
        self._op: assembly.SumOperator | None = None  # fixed + coupling, for Krylov products

        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix(self.prefix)
        self._options = {**SOLVER_OPTIONS[params.solver], **(petsc_options or {})}
        with scoped_options(self.prefix, self._options):
            self.ksp.setFromOptions()
        # start each Krylov solve from the previous step's solution (it changes little)
        self.ksp.setInitialGuessNonzero(params.solver != "lu")
        # a direct solve with the same factorisation, right after it is computed
        self._direct = PETSc.KSP().create(comm)
        self._direct.setType("preonly")
        self._direct.setPC(self.ksp.getPC())
        self._P: PETSc.Mat | None = None  # the matrix whose factorisation the KSP holds
        self._P_build = -1  # which build of the fixed matrix _P is a copy of (its sparsity)
        self._refactor_due = False  # the last Krylov solve needed too many iterations
        self._factor_seconds = 0.0  # what the current factorisation cost
        self.factorisations = 0
        self.krylov_iterations = 0
        self._xf: PETSc.Vec | None = None  # flat solution (kept: the next initial guess)
        self._bf: PETSc.Vec | None = None  # flat right-hand side
        self._history: list[np.ndarray] = []  # the last solutions (local flat arrays)
        self._solves = 0
        self.checked_collocation = False

    # -- sizes -------------------------------------------------------------------------
    def dofs(self) -> dict[str, int]:
        """Global number of unknowns per field, and in all."""
        d = {
            name: assembly.layout(V)[1]
            for name, V in (
                ("fluid_velocity", self.V),
                ("fluid_pressure", self.Q),
                ("solid_displacement", self.W),
                ("solid_pressure", self.R),
            )
        }
        d["multipliers"] = 2 * self.multipliers.size
        d["multiplier_points"] = self.multipliers.size
        d["total"] = (
            sum(
                d[k]
                for k in (
                    "fluid_velocity",
                    "fluid_pressure",
                    "solid_displacement",
                    "solid_pressure",
                )
            )
            + d["solid_displacement"]
        )
        return d

    # -- coupling ----------------------------------------------------------------------
    def update_coupling(self) -> None:
        """Rebuild ``N_f`` (and ``I``, ``P``) at the current multiplier and Gauss points.

        Note:
            Collective.
        """
        if self._C and not self.params.geometry_update:
            return  # points stay at the undeformed positions: nothing to rebuild
        moved = self.u if self.params.geometry_update else self._u_zero
        with self.timings.phase("coupling"):
            # blocks of eq. (29): 0 v, 1 p, 2 u, 3 p_s, 4 lambda. Each group is rebuilt
            # with new triplet indices only if its points changed cells; else only the
            # values are recomputed, in the same order.
            x = self.multipliers.positions(moved)
            cells = self._locators[0].locate(x)
            new = "multipliers" not in self._C or self._locators[0].changed
            Nf, _ = collocation_coo(
                self.V, self.bcs_f, x, self.multipliers.nodes, cells=cells, indices=new
            )
            self._update_group("multipliers", {"N_f": Nf}, new)
            if self.quadrature is not None:
                xq = self.quadrature.positions(moved)
                cells_q = self._locators[1].locate(xq)
                new = "stress" not in self._C or self._locators[1].changed
                I, P = fluid_stress_coo(
                    self.V,
                    self.Q,
                    self.bcs_f,
                    self.quadrature,
                    xq,
                    self.params.eta,
                    cells=cells_q,
                    indices=new,
                )
                self._update_group("stress", {"I": I, "P": P}, new)
        if not self.checked_collocation:
            self.check_collocation()
            self.checked_collocation = True

    #: the coupling blocks of each group, ``(name, row block, column block, transposed)``
    _GROUPS = {
        "multipliers": [("N_f", 0, 4, False), ("N_f", 4, 0, True)],
        "stress": [("I", 2, 0, False), ("P", 2, 1, False)],
    }

    def _update_group(self, group: str, blocks: dict[str, COO], new: bool) -> None:
        """Put a group's triplets into its flat coupling matrix ``_C[group]``.

        With ``new`` the indices are those of ``blocks``; otherwise ``blocks``
        carry values only, in the order of the last build.
        """
        if not new:
            self._coo.update({k: (*self._coo[k][:2], v[2]) for k, v in blocks.items()})
            vals = np.concatenate([blocks[name][2] for name, *_ in self._GROUPS[group]])
            size = self._flat.size
            assembly.coo_matrix(self.comm, (None, None, vals), size, size, A=self._C[group])
            return
        self._coo.update(blocks)
        parts = []
        for name, rb, cb, transposed in self._GROUPS[group]:
            r, c, v = blocks[name]
            parts.append((rb, cb, (c, r, v) if transposed else (r, c, v)))
        self._set_coupling(group, assembly.flat_coo(self._flat, parts))

    def _set_coupling(self, group: str, coo: COO) -> None:
        """Put flat triplets into ``_C[group]``, in place if their indices are unchanged.

        Refilling in place is safe: the factorised matrix is a separate sum,
        not a view of the coupling matrices.
        """
        rows, cols, _ = coo
        size = self._flat.size
        same = _same_indices(self._C_index.get(group), (rows, cols))
        if self.comm.allreduce(same, op=MPI.LAND):
            assembly.coo_matrix(self.comm, coo, size, size, A=self._C[group])
            return
        if group in self._C:
            self._C[group].destroy()
        self._C[group] = assembly.coo_matrix(self.comm, coo, size, size)
        self._C_index[group] = (rows, cols)
        if self._op is not None:
            self._op.Cs = list(self._C.values())

    def check_collocation(self) -> None:
        """Refuse collocation points that the fluid velocity space cannot carry.

        The constraint rows ``N_f^T`` must be linearly independent, or the
        system is singular (the extreme form of the paper's locking, section
        5.4). This factorises the small Gram matrix ``N_f^T N_f`` (one row per
        multiplier) with MUMPS' null-pivot detection, before the big system.

        Raises:
            CollocationError: With the number of dependent constraints.

        Note:
            Collective.
        """
        with self.timings.phase("collocation check"):
            coo = self._coo["N_f"]
            lV, lW = assembly.layout(self.V), assembly.layout(self.W)
            Nf = assembly.coo_matrix(self.comm, coo, lV, lW)
            NfT = assembly.coo_matrix(self.comm, (coo[1], coo[0], coo[2]), lW, lV)
            M = NfT.matMult(Nf)
            Nf.destroy()
            NfT.destroy()
            M.axpy(1.0, self.Z, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            ksp = PETSc.KSP().create(self.comm)
            ksp.setOperators(M)
            ksp.setType("preonly")
            pc = ksp.getPC()
            pc.setType("cholesky")
            pc.setFactorSolverType("mumps")
            pc.setFactorSetUpSolverType()
            F = pc.getFactorMatrix()
            F.setMumpsIcntl(24, 1)  # null pivot detection
            F.setMumpsCntl(3, 1e-10)  # relative threshold
            pc.setUp()
            nulls = F.getMumpsInfog(28)
            ksp.destroy()
            M.destroy()
        if nulls > 0:
            p = self.params
            raise CollocationError(
                f"collocation too dense: {nulls} of the {2 * self.multipliers.size} multiplier "
                f"constraints at the solid nodes of S({p.solid[0]}x{p.solid[1]}) are linearly "
                f"dependent on the Q2 velocity of F({p.fluid[0]}x{p.fluid[1]}), so the system is "
                "singular (the paper's locking, section 5.4). Use a coarser solid mesh, a finer "
                "fluid mesh, or the B set (multipliers on the boundary only)."
            )
        hs = min(
            self.params.bar_width / self.params.solid[0],
            self.params.bar_height / self.params.solid[1],
        )
        hf = min(
            self.params.length / self.params.fluid[0], self.params.height / self.params.fluid[1]
        )
        if hs < hf * (1 - 1e-12) and self.comm.rank == 0:
            logger.warning(
                "solid cells (%.3g) are smaller than fluid cells (%.3g): the paper reports "
                "locking in this regime (section 5.4)",
                hs,
                hf,
            )

    # -- one linear solve --------------------------------------------------------------
    def _fixed_matrix(self, steady: bool, rebuild: bool = False) -> PETSc.Mat:
        """AIJ matrix of the blocks that never change (all but the coupling blocks).

        Built once, and again (``rebuild``) when the coupling's sparsity has
        changed and a sum must be formed. The nest is converted to one AIJ
        matrix (MUMPS solves about four times faster on flat vectors than
        through VecNest, measured); its rows are numbered block after block on
        each process (:class:`assembly.FlatLayout`).
        """
        if rebuild or self._fixed is None or self._fixed_steady != steady:
            if self._fixed is not None:
                self._fixed.destroy()
            # the whole system at the current points, then the coupling taken out again:
            # the fixed matrix keeps the coupling's sparsity (with zeros), so that
            # fixed + coupling is a cheap in-place sum while the points keep their cells
            lV, lQ, lW = (assembly.layout(S) for S in (self.V, self.Q, self.W))
            Nf = self._coo["N_f"]
            coupling = {
                (0, 4): assembly.coo_matrix(self.comm, Nf, lV, lW),
                (4, 0): assembly.coo_matrix(self.comm, (Nf[1], Nf[0], Nf[2]), lW, lV),
            }
            if "I" in self._coo:
                coupling[2, 0] = assembly.coo_matrix(self.comm, self._coo["I"], lW, lV)
                coupling[2, 1] = assembly.coo_matrix(self.comm, self._coo["P"], lW, lQ)
            blocks = [
                [self.K_f, self.G_f, None, None, coupling[0, 4]],
                [self.G_fT, None, None, None, None],
                [coupling.get((2, 0)), coupling.get((2, 1)), self.K_s, self.G_s, self.N_s],
                [None, None, self.G_sT, None, None],
                [coupling[4, 0], None, None if steady else self.N_sT_dt, None, self.Z],
            ]
            A = assembly.nest_matrix(blocks, self.comm)
            A.convert(PETSc.Mat.Type.AIJ)  # in place: A becomes AIJ
            for M in coupling.values():
                M.destroy()
            for C in self._C.values():
                A.axpy(-1.0, C, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
            self._fixed = A
            self._fixed_pattern = dict(self._C_index)
            self._fixed_steady = steady
            self._fixed_builds += 1
            if self._op is not None:
                self._op.destroy()
            self._op = assembly.SumOperator(self._fixed, list(self._C.values()))
        self._op.Cs = list(self._C.values())
        return self._fixed

    def _assembled(self, steady: bool) -> PETSc.Mat:
        """A new AIJ matrix: the whole system at the current points.

        A copy of the fixed matrix plus the coupling, added in place (the
        fixed matrix holds the coupling's sparsity; about 4 ms at F(50x50),
        against 20 ms for a sum with a new sparsity). When points have moved
        into other cells since the fixed matrix was built, it is rebuilt with
        the new sparsity first.
        """
        if not self._fixed_sparsity(steady):
            self._fixed_matrix(steady, rebuild=True)  # with the current coupling sparsity
        return self._op.assembled(subset=True)

    def _fixed_sparsity(self, steady: bool) -> bool:
        """Whether the coupling has the sparsity the fixed matrix holds (on every process)."""
        self._fixed_matrix(steady)
        same = self._fixed_pattern.keys() == self._C_index.keys() and all(
            _same_indices(self._fixed_pattern[g], idx) for g, idx in self._C_index.items()
        )
        return bool(self.comm.allreduce(same, op=MPI.LAND))

    def _rhs(self, steady: bool, b: PETSc.Vec) -> None:
        """The right-hand side at the current state, into the flat vector ``b``."""
        with self.b_u.localForm() as loc:
            loc.set(0.0)
        if not steady:
            dolfinx.fem.petsc.assemble_vector(self.b_u, self._L_u)
            self.b_u.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
            dolfinx.fem.petsc.set_bc(self.b_u, self.bcs_s)
        zq, zr, zl = self._zeros
        self._flat.to_flat([self.b_v, zq, self.b_u, zr, zl], b)

    def system(self, steady: bool) -> tuple[PETSc.Mat, PETSc.Vec]:
        """The assembled system matrix (AIJ, flat numbering) and right-hand side, now.

        New objects, to be destroyed by the caller; the solver itself
        assembles the whole matrix only to factorise it.

        Note:
            Collective.
        """
        A = self._assembled(steady)
        b = A.createVecLeft()
        self._rhs(steady, b)
        return A, b

    def solve(self, steady: bool, guess_ratio: float = 0.0) -> None:
        """Assemble and solve the system at the current configuration.

        The solution goes to ``v, p, du, dps, lam`` (in steady mode ``du, dps``
        hold the total displacement and pressure).

        Args:
            steady: Solve the steady system (constraint ``N_f^T v = 0``).
            guess_ratio: Krylov strategies start from the last solution plus
                the next change predicted from the last ones
                (:meth:`_extrapolate`); with only one change known, this
                ratio (of the last two changes) times that change.

        Raises:
            SolverError: If the factorisation fails or the solution is not finite.

        Note:
            Collective.
        """
        with self.timings.phase("assembly"):
            self._fixed_matrix(steady)
            if self._xf is None:
                self._xf, self._bf = self._fixed.createVecs()
                self._xf.set(0.0)
            self._rhs(steady, self._bf)
        if self.params.solver != "lu" and self._solves >= 1:
            self._extrapolate(guess_ratio)
        reason = self._solve_with(self._bf)
        if reason < 0:
            raise SolverError(self._factor_failure(reason))
        self._solves += 1
        self._flat.from_flat(self._xf, self._unknowns)
        for f in (self.v, self.p, self.du, self.dps, self.lam):
            f.x.scatter_forward()
        norm = self._xf.norm()
        if not np.isfinite(norm):
            raise SolverError(
                "the solution contains NaN or Inf: the system is (nearly) singular or a parameter "
                "is extreme; check E, eta, dt and the mesh sizes"
            )

    def _extrapolate(self, ratio: float) -> None:
        """Initial guess from the last solutions: the next change predicted from the last ones.

        The pseudo-time (and steady) iterates converge geometrically. The
        next change ``e_k`` is predicted as a combination of the last ``m``
        changes whose coefficients best (least squares) reproduced the last
        change from the ones before it; with one change known,
        ``e_k = ratio e_(k-1)``. The residual is that of the current matrix,
        so the answer is as accurate as before; only the iterations fall.
        """
        m = GUESS_CHANGES
        xf = self._xf
        hist = self._history
        hist.insert(0, xf.getArray(readonly=True).copy())
        del hist[m + 2 :]
        if len(hist) < 2:
            return
        e = [hist[i] - hist[i + 1] for i in range(len(hist) - 1)]  # e[0] the last change
        q = min(m, len(e) - 1)
        if q == 0:
            if ratio > 0:
                xf.getArray()[:] += ratio * e[0]
            return
        Ebasis = np.array(e[1 : q + 1])  # fit e[0] ~ sum a_j e[j]
        G = self.comm.allreduce(Ebasis @ Ebasis.T)
        r = self.comm.allreduce(Ebasis @ e[0])
        try:
            coef = np.linalg.lstsq(G, r, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            return
        pred = sum(c * e[j] for j, c in enumerate(coef))
        xf.getArray()[:] += pred

    def direct_solve_seconds(self) -> tuple[float, float]:
        """Time one fresh MUMPS factorisation and one solve of the current system.

        The cost floor of the method, for benchmarks: a new KSP (``preonly``,
        LU, MUMPS with the solver's options) on the assembled matrix of the
        current configuration. The solver's own state is left untouched.

        Returns:
            ``(factorisation_s, solve_s)``, the maximum over processes.

        Note:
            Collective.
        """
        A, b = self.system(self.params.steady)
        x = A.createVecRight()
        ksp = PETSc.KSP().create(self.comm)
        prefix = "fsi_dlm_baseline_"
        ksp.setOptionsPrefix(prefix)
        with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
            ksp.setFromOptions()
            ksp.setOperators(A)
            self.comm.Barrier()
            t0 = time.perf_counter()
            ksp.setUp()
            t1 = time.perf_counter()
        ksp.solve(b, x)
        t2 = time.perf_counter()
        times = (
            self.comm.allreduce(t1 - t0, op=MPI.MAX),
            self.comm.allreduce(t2 - t1, op=MPI.MAX),
        )
        for obj in (ksp, x, b, A):
            obj.destroy()
        return times

    def _solve_with(self, b: PETSc.Vec) -> int:
        """Solve the current system for ``b``, reusing the last factorisation where allowed.

        ``lu``: factorise the assembled matrix every time. ``reuse``/``blr``:
        keep the factorisation of an earlier matrix as the preconditioner of a
        Krylov solve (FGMRES) whose products are those of the current matrix
        (:class:`assembly.SumOperator`, never assembled), and refactorise only
        when a Krylov solve fails (then solved again at once) or needs more
        than ``REFACTOR_ITERATIONS`` iterations and more time than the
        factorisation took (its answer is kept; the next system is
        factorised). The matrix changes between steps only through the moved
        multiplier points, so the old factorisation stays an excellent
        preconditioner.
        """
        reuse = self.params.solver != "lu" and self._P is not None and not self._refactor_due
        if reuse:
            self.ksp.setOperators(self._op.mat, self._P)
        else:
            self._factorise()
        # a fresh factorisation is exact: solve directly, without Krylov products
        ksp = self.ksp if reuse else self._direct
        t0 = time.perf_counter()
        with self.timings.phase("solve"):
            ksp.solve(b, self._xf)
        reason, its = ksp.getConvergedReason(), ksp.getIterationNumber()
        krylov_seconds = self.comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        if reuse and reason < 0:
            logger.debug(
                "Krylov solve failed (reason %d, %d iterations): refactorising", reason, its
            )
            self.krylov_iterations += its
            self._factorise()
            with self.timings.phase("solve"):
                self._direct.solve(b, self._xf)
            reason, its = self._direct.getConvergedReason(), self._direct.getIterationNumber()
        elif reuse and its > REFACTOR_ITERATIONS and krylov_seconds > self._factor_seconds:
            # converged, but the preconditioner has aged so much that one Krylov
            # solve costs more than a factorisation: keep this solution and
            # factorise the next system instead
            logger.debug("Krylov solve took %d iterations: refactorising next time", its)
            self._refactor_due = True
        self.krylov_iterations += its
        logger.debug(
            "linear solve: %d Krylov iterations, %d factorisations so far", its, self.factorisations
        )
        return reason

    def _factorise(self) -> None:
        """Assemble the current matrix and factorise it (the KSP's preconditioner).

        While the points keep the cells of the last factorisation, the
        factorised matrix is refilled in place (same sparsity): MUMPS then
        repeats only the numerical factorisation, not its analysis (ordering
        and symbolic factorisation).
        """
        with self.timings.phase("assembly"):
            steady = self._fixed_steady
            same = self._fixed_sparsity(steady) and self._P_build == self._fixed_builds
            if self._P is not None and same:
                P = self._op.assembled(out=self._P)
            else:
                P = self._assembled(steady)
                self._P_build = self._fixed_builds
        if self._P is not None and self._P is not P:
            self._P.destroy()
        lu = self.params.solver == "lu"
        self.ksp.setOperators(P if lu else self._op.mat, P)
        self._P = P
        self._refactor_due = False
        t0 = time.perf_counter()
        with self.timings.phase("factorisation"), scoped_options(self.prefix, self._options):
            self.ksp.setUp()  # MUMPS reads its mat_mumps_* options here
        # the slowest rank's time, so that every rank takes the same decisions
        self._factor_seconds = self.comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        self.factorisations += 1

    def _factor_failure(self, reason: int) -> str:
        """Words for a failed linear solve: the KSP reason and MUMPS' INFOG(1), INFOG(2)."""
        p = self.params
        if reason == PETSc.KSP.ConvergedReason.DIVERGED_NANORINF:
            return (
                f"NaN or Inf appeared in the linear solve (KSP reason {reason}): the system is "
                f"singular or a parameter is extreme (E = {p.E:g}, eta = {p.eta:g}, "
                f"dt = {p.dt:g}); use values of order one relative to each other"
            )
        try:
            F = self.ksp.getPC().getFactorMatrix()
            infog1, infog2 = F.getMumpsInfog(1), F.getMumpsInfog(2)
        except PETSc.Error:
            infog1 = infog2 = None
        causes = {
            -10: "the matrix is numerically singular (collocation too dense for the fluid mesh, "
            "or a multiplier at a pinned node)",
            -9: "MUMPS ran out of its work space (or the matrix holds Inf); "
            "raise -mat_mumps_icntl_14",
            -8: "MUMPS ran out of its work space; raise -mat_mumps_icntl_14",
            -13: "MUMPS could not allocate memory: the problem is too large for this machine",
            -19: "MUMPS needs more memory than -mat_mumps_icntl_23 allows",
            -20: "MUMPS needs more memory than -mat_mumps_icntl_23 allows",
        }
        cause = causes.get(infog1, "see the MUMPS manual for this INFOG(1) code")
        return (
            f"the linear solve failed (KSP reason {reason}, MUMPS INFOG(1) = {infog1}, "
            f"INFOG(2) = {infog2}): {cause}"
        )

    # -- the loops ---------------------------------------------------------------------
    def run(
        self,
        on_step: Callable[["DLMSolver", int, float], None] | None = None,
        state: dict | None = None,
    ) -> Result:
        """Run pseudo-time stepping (or the steady passes) to convergence.

        Args:
            on_step: Called after every step with ``(solver, step, tc)``.
            state: Loop state from a checkpoint (``step``, ``tc``, ``ref_norm``)
                to continue from; the totals ``u``, ``ps`` must already be loaded.

        Returns:
            The outcome; on failure ``converged`` is False and ``reason`` says why.

        Note:
            Collective.
        """
        p = self.params
        steady = p.steady
        tcs: list[float] = list(state["tc"]) if state else []
        ref_norm = state.get("ref_norm") if state else None
        step = int(state["step"]) if state else 0
        self.ref_norm = ref_norm
        while step < p.max_steps:
            t0 = time.perf_counter()
            self.update_coupling()
            if self.params.solver != "lu":
                self.ksp.setTolerances(rtol=krylov_rtol(tcs[-1] if tcs else 1.0))
            ratio = 0.0  # of the last two changes, for the initial guess
            if len(tcs) >= 2 and tcs[-2] > 0:
                ratio = float(np.clip(tcs[-1] / tcs[-2], 0.0, 1.0))
            self.solve(steady, guess_ratio=ratio)
            if steady:
                diff = self.du.x.petsc_vec.copy()
                diff.axpy(-1.0, self.u.x.petsc_vec)
                change = diff.norm()
                diff.destroy()
                self.du.x.petsc_vec.copy(self.u.x.petsc_vec)
                self.dps.x.petsc_vec.copy(self.ps.x.petsc_vec)
            else:
                change = self.du.x.petsc_vec.norm()
                self.u.x.petsc_vec.axpy(1.0, self.du.x.petsc_vec)
                self.ps.x.petsc_vec.axpy(1.0, self.dps.x.petsc_vec)
            self.u.x.scatter_forward()
            self.ps.x.scatter_forward()
            if ref_norm is None:
                ref_norm = change if change > 0 else 1.0
                self.ref_norm = ref_norm
            tc = change / ref_norm
            tcs.append(tc)
            step += 1
            self.step = step
            if self.comm.rank == 0:
                logger.info(
                    "%s %4d  t_c = %.3e  (%.2f s)",
                    "pass" if steady else "step",
                    step,
                    tc,
                    time.perf_counter() - t0,
                )
            if on_step is not None:
                on_step(self, step, tc)
            if tc <= p.tol:
                return Result(True, step, tcs)
            if not np.isfinite(tc) or tc > 1e6:
                return Result(
                    False, step, tcs, f"diverged at step {step} (t_c = {tc:.3e}); use a smaller dt"
                )
        return Result(
            False,
            step,
            tcs,
            f"not converged in max_steps = {p.max_steps} (last t_c = {tcs[-1]:.3e} > tol = "
            f"{p.tol:g}); raise --max-steps, or raise --dt to take larger pseudo-time steps",
        )
