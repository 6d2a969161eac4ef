# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""One elastic solid inside the engine: its spaces, unknowns, fixed blocks and coupling points.

A :class:`SolidBody` is built from the problem's :class:`fsi_dlm.spec.problem.Solid`
declaration. It owns the solid's vector Q1 displacement and P0 pressure
spaces, the total state (``u``, ``ps``), the unknowns of a step (``du``,
``dps``, ``lam``), the elasticity blocks (assembled once: the solid is
linear and written on its undeformed configuration), the multiplier points
and, for SV sets, the Gauss points at which the fluid stress is evaluated.
The multipliers share the solid's dofs; a node without a multiplier (a pinned
node, unless the solid asks for ``pinned_multipliers``, or an interior node of
a B set) keeps an identity row (``Z``).
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem
from fsi_dlm.errors import ConfigError
from fsi_dlm.fem import assembly
from fsi_dlm.fem.coupling import MultiplierPoints, PointLocator, SolidQuadrature, collocation_coo
from fsi_dlm.forms import elasticity_blocks, prestress
from fsi_dlm.physics.hyperelastic import NeoHookean
from fsi_dlm.spec.problem import Solid
from fsi_dlm.timing import Timings

__all__ = ["MATERIALS", "SolidBody", "min_edge"]

#: The solid materials: the paper's linear solid and the finite-strain neo-Hookean one.
MATERIALS = ("linear", "neo-hookean")


class SolidBody:
    """The engine's state of one solid.

    Args:
        spec: The problem's declaration of the solid.
        fluid_tree: Bounding-box tree of the fluid cells (shared by all solids).
        fluid_mesh: The fluid mesh (for point location).
        dt: Pseudo-time step (the ``-N_s^T / dt`` block).
        timings: Where the phases ``forms``, ``assembly`` and ``coupling`` go.

    Attributes:
        name, mesh, W, R: Name, mesh and spaces.
        mu: Shear modulus (a ``fem.Constant`` on the solid mesh).
        u, ps: Total displacement and pressure.
        du, dps, lam: Unknowns of the last solve (increments in pseudo-time,
            totals in steady mode; multipliers, zero where a node has none).
        force: External force per unit (undeformed) volume, a ``fem.Constant``
            (zero; a ``loaded`` solid's is set by the setup's ``forces`` every
            step and enters the displacement rows' right-hand side as
            ``int force . w dX``).
        bcs: The pinned nodes' Dirichlet conditions (empty for a free solid).
        multipliers: The multiplier points.
        quadrature: Gauss points for the fluid stress (SV sets), else None.

    Note:
        Collective.
    """

    def __init__(self, spec: Solid, fluid_mesh, fluid_tree, dt: float, timings=None):
        t = timings if timings is not None else Timings()
        self.spec = spec
        self.name = spec.name
        self.mesh = sm = spec.mesh
        gdim = sm.geometry.dim
        self.W = fem.functionspace(sm, ("Lagrange", 1, (gdim,)))
        self.R = fem.functionspace(sm, ("DG", 0))
        self.mu = fem.Constant(sm, default_scalar_type(spec.mu))
        self.force = fem.Constant(sm, np.zeros(gdim, dtype=default_scalar_type))
        fdim = sm.topology.dim - 1
        pinned = spec.pinned_facets()
        zero = np.zeros(gdim, dtype=default_scalar_type)
        self.bcs = []
        if spec.pinned is not None:
            dofs = fem.locate_dofs_topological(self.W, fdim, pinned)
            self.bcs = [fem.dirichletbc(zero, dofs, self.W)]
        self.u = fem.Function(self.W, name="displacement")
        self.ps = fem.Function(self.R, name="solid_pressure")
        self.du = fem.Function(self.W, name="displacement_increment")
        self.dps = fem.Function(self.R, name="solid_pressure_increment")
        self.lam = fem.Function(self.W, name="multiplier")
        self.u_zero = fem.Function(self.W)

        if spec.material not in MATERIALS:
            raise ConfigError(
                f"solid {spec.name!r}: material = {spec.material!r}: must be one of "
                f"{', '.join(MATERIALS)}"
            )
        with t.phase("forms"):
            a_uu, a_up, a_pu = elasticity_blocks(self.W, self.R, self.mu)
            self._a = [fem.form(a) for a in (a_uu, a_up, a_pu)]
            self._L_u = fem.form(prestress(self.u, self.ps, self.W, self.mu))
            self.nonlinear = NeoHookean(self) if spec.material == "neo-hookean" else None
            self._L_f = None
            if spec.loaded:
                self._L_f = fem.form(ufl.inner(self.force, ufl.TestFunction(self.W)) * ufl.dx)
        with t.phase("assembly"):
            bs = self.bcs
            self.K_s = assembly.assemble_block(self._a[0], bs, 1.0)
            self.G_s = assembly.assemble_block(self._a[1], bs)
            self.G_sT = assembly.assemble_block(self._a[2], bs)
            self.b_u = assembly.zero_vector(self.W)
            self.zero_p = assembly.zero_vector(self.R)
            self.zero_lam = assembly.zero_vector(self.W)
            self._load = assembly.zero_vector(self.W) if spec.loaded else None
        with t.phase("coupling"):
            self._couple(fluid_mesh, fluid_tree, dt)

    def _couple(self, fluid_mesh, fluid_tree, dt: float) -> None:
        """The multiplier (and Gauss) points, their locators and the ``N_s``, ``Z`` blocks."""
        spec, comm, gdim = self.spec, self.mesh.comm, self.mesh.geometry.dim
        imap = self.W.dofmap.index_map
        pinned = np.zeros(imap.size_local + imap.num_ghosts, dtype=bool)
        for bc in self.bcs:
            pinned[bc.dof_indices()[0] // gdim] = True
        exclude = None if spec.pinned_multipliers else pinned
        self.multipliers = MultiplierPoints(self.W, spec.distributed, exclude=exclude)
        self.quadrature = SolidQuadrature(self.W, self.bcs) if spec.fluid_stress else None
        # the points move a little each step: keep their cells while they stay inside
        self.locators = (PointLocator(fluid_mesh, fluid_tree), PointLocator(fluid_mesh, fluid_tree))
        own = np.repeat(self.multipliers.mask[: imap.size_local].astype(float), gdim)
        # a pinned node's multiplier (pinned_multipliers) holds the fluid at rest there; its
        # force goes to the support: no N_s entries in the pinned (identity) displacement rows
        free = np.repeat(~pinned[: imap.size_local], gdim).astype(float)
        nW = assembly.layout(self.W)
        self.N_s = assembly.diagonal_matrix(comm, -own * free, nW)  # the -N_s block
        self.Z = assembly.diagonal_matrix(comm, 1.0 - own, nW)
        self._own = own * free
        self.set_dt(dt)
        if self.nonlinear is not None:  # the tangents' places in the fixed matrix, zeros
            self.zero_W = assembly.diagonal_matrix(comm, 0.0 * own, nW)
            self.zero_R = assembly.diagonal_matrix(
                comm, np.zeros(assembly.layout(self.R)[0]), assembly.layout(self.R)
            )

    def set_dt(self, dt: float) -> None:
        """The time step of the ``-N_s^T / dt`` block."""
        self.dt = dt
        self.N_sT_dt = assembly.diagonal_matrix(
            self.mesh.comm, -self._own / dt, assembly.layout(self.W)
        )

    def rhs_blocks(self) -> list:
        """The solid's right-hand-side blocks ``(u, p_s, lambda)`` after :meth:`rhs`."""
        if self.nonlinear is not None:
            b_u = self.b_u if self._L_f is not None else self.nonlinear.b_u
            return [b_u, self.nonlinear.b_p, self.zero_lam]
        return [self.b_u, self.zero_p, self.zero_lam]

    def unknowns(self) -> list[fem.Function]:
        """The solid's unknowns of a step, in block order."""
        return [self.du, self.dps, self.lam]

    def rhs(self, steady: bool) -> None:
        """Assemble the solid's right-hand side into :attr:`b_u` (prestress in pseudo-time).

        A neo-Hookean solid's right-hand side is its Newton right-hand side,
        assembled with its tangents (:meth:`fsi_dlm.physics.hyperelastic.NeoHookean.iterate`).

        Note:
            Collective.
        """
        if self.nonlinear is not None:
            if self._L_f is not None:  # its Newton right-hand side plus the load
                self.nonlinear.b_u.copy(self.b_u)
                self._add_load()
            return
        with self.b_u.localForm() as loc:
            loc.set(0.0)
        if not steady:
            dolfinx.fem.petsc.assemble_vector(self.b_u, self._L_u)
            self.b_u.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
            dolfinx.fem.petsc.set_bc(self.b_u, self.bcs)
        if self._L_f is not None:
            self._add_load()

    def _add_load(self) -> None:
        """Add ``int force . w dX`` to :attr:`b_u` (owned entries; zero on pinned nodes)."""
        load = self._load
        with load.localForm() as loc:
            loc.set(0.0)
        dolfinx.fem.petsc.assemble_vector(load, self._L_f)
        load.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(load, self.bcs)  # zero on pinned nodes
        self.b_u.axpy(1.0, load)

    def moved(self, geometry_update: bool) -> fem.Function:
        """The displacement that moves the points: ``u``, or zero (points kept undeformed)."""
        return self.u if geometry_update else self.u_zero

    def dofs(self) -> dict[str, int]:
        """Global number of the solid's unknowns."""
        return {
            "solid_displacement": assembly.layout(self.W)[1],
            "solid_pressure": assembly.layout(self.R)[1],
            "multipliers": self.W.mesh.geometry.dim * self.multipliers.size,
            "multiplier_points": self.multipliers.size,
        }

    def dependent_constraints(self, V, bcs_f, geometry_update: bool, wrap=None) -> int:
        """How many multiplier constraints are dependent: null pivots of ``N_f^T N_f + Z``.

        MUMPS Cholesky with null-pivot detection (INFOG(28)) of the small Gram
        matrix of the constraint rows, one row per multiplier. ``wrap`` maps
        points to their periodic images (``(images, jumps)``), or None.

        Note:
            Collective.
        """
        s, comm = self, self.mesh.comm
        x = s.multipliers.positions(s.moved(geometry_update))
        if wrap is not None:
            x = wrap(x)[0]
        cells = s.locators[0].locate(x)
        coo, _ = collocation_coo(V, bcs_f, x, s.multipliers.nodes, cells=cells)
        lV, lW = assembly.layout(V), assembly.layout(s.W)
        Nf = assembly.coo_matrix(comm, coo, lV, lW)
        NfT = assembly.coo_matrix(comm, (coo[1], coo[0], coo[2]), lW, lV)
        M = NfT.matMult(Nf)
        Nf.destroy()
        NfT.destroy()
        M.axpy(1.0, s.Z, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        ksp = PETSc.KSP().create(comm)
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
        return nulls


def min_edge(msh) -> float:
    """Shortest cell edge of a mesh (over all processes): its finest resolution."""
    msh.topology.create_entities(1)
    n = msh.topology.index_map(1).size_local
    local = float(np.min(msh.h(1, np.arange(n, dtype=np.int32)))) if n else np.inf
    return msh.comm.allreduce(local, op=MPI.MIN)
