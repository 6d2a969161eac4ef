# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The fluid inside the engine: its spaces, boundary conditions, blocks and loads.

A :class:`FluidBody` is built from the problem's :class:`fsi_dlm.spec.problem.Fluid`:
the Q2 velocity and P1-discontinuous pressure spaces (the paper's element) on
the mesh that covers the whole domain, the Dirichlet conditions of its
no-slip and prescribed-velocity parts, the loads of its pressure and
traction parts and of the body force, and the Stokes blocks (assembled
once). Nonzero prescribed velocities are lifted to the right-hand side
(:meth:`FluidBody.prescribed`).

Periodic parts (:class:`fsi_dlm.spec.problem.Periodic`) are imposed by a
prolongation ``P`` (:class:`fsi_dlm.fem.periodic.PeriodicMap`, built by
:class:`fsi_dlm.physics.periodic_fluid.PeriodicFluid`): the velocity unknown
is then the reduced vector ``v_r`` of the masters, ``v = P v_r + g``; the
blocks and loads the engine reads (``K_f, G_f, G_fT, b_v, b_p``) are the
reduced ones, ``P^T K P``, ``P^T G``, ``G^T P``, ``P^T (b_v - K g)`` and
``b_p - G^T g``, and the offset ``g`` (jumps, shares of prescribed values)
joins the prescribed velocities in :attr:`FluidBody.lift`, so that the
engine's lifting of the coupling rows covers it. A sliding pair changes ``P``
with time (:meth:`FluidBody.set_time`).
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem
from fsi_dlm.errors import ConfigError
from fsi_dlm.fem import assembly
from fsi_dlm.forms import body_load, inlet_traction, stokes_blocks, traction_load
from fsi_dlm.physics.periodic_fluid import PeriodicFluid, allreduce_array
from fsi_dlm.spec import problem
from fsi_dlm.timing import Timings

__all__ = ["FluidBody"]


class FluidBody:
    """The engine's state of the fluid.

    Args:
        fluid: The problem's declaration of the fluid domain.
        timings: Where the phases ``forms`` and ``assembly`` go.

    Attributes:
        mesh, facet_tags: The mesh over the whole domain and its boundary tags.
        V, Q: Velocity (vector Q2) and pressure (basix ``DPC`` 1) spaces.
        eta: Viscosity (a ``fem.Constant``).
        bcs: Dirichlet conditions of the velocity.
        lift: The prescribed velocities on the Dirichlet dofs (zero elsewhere)
            when some are nonzero, else None.
        K_f, G_f, G_fT: The Stokes blocks (Dirichlet rows and columns removed).
        b_v, b_p: Right-hand sides of the momentum and continuity rows.
        closed: Every part prescribes the velocity (a closed domain).
        mean_row, mean_col, r: A closed domain's zero-mean pressure constraint,
            its transpose and its multiplier (:meth:`_zero_mean`), else None.

    Raises:
        ConfigError: On an unknown condition, or a closed domain whose
            prescribed velocity carries a net flux.

    Note:
        Collective.
    """

    def __init__(self, fluid: problem.Fluid, timings=None):
        t = timings if timings is not None else Timings()
        self.spec = fluid
        self.mesh = fm = fluid.mesh
        self.facet_tags = fluid.facet_tags
        self.V = fem.functionspace(fm, ("Lagrange", 2, (fm.geometry.dim,)))
        self.Q = fem.functionspace(fm, basix.ufl.element("DPC", fm.basix_cell(), 1))
        self.eta = fem.Constant(fm, default_scalar_type(fluid.eta))
        with t.phase("forms"):
            self._conditions(fluid)  # with the load forms
            a_vv, a_vp, a_pv = stokes_blocks(self.V, self.Q, self.eta)
            self._a = {k: fem.form(f) for k, f in dict(vv=a_vv, vp=a_vp, pv=a_pv).items()}
        with t.phase("assembly"):
            self.K_f = assembly.assemble_block(self._a["vv"], self.bcs, 1.0)
            self.G_f = assembly.assemble_block(self._a["vp"], self.bcs)
            self.G_fT = assembly.assemble_block(self._a["pv"], self.bcs)
            self._rhs()
            self.mean_row = self.mean_col = self.r = None
            if self.closed:
                self._zero_mean()
            #: the periodic reduction (None without periodic parts)
            self.periodic = PeriodicFluid(self) if self._periodic_parts else None

    # -- periodic parts (all the engine needs of them) ------------------------------------
    @property
    def version(self) -> int:
        """Changes whenever the reduced blocks do (a sliding pair moved)."""
        return 0 if self.periodic is None else self.periodic.version

    def set_time(self, t: float) -> bool:
        """Move the sliding pairs to time ``t``; whether the reduced blocks changed."""
        return False if self.periodic is None else self.periodic.set_time(t)

    def velocity_unknown(self, v: fem.Function) -> PETSc.Vec:
        """The PETSc vector of the velocity unknown: ``v``'s own, or the reduced ``v_r``."""
        return v.x.petsc_vec if self.periodic is None else self.periodic.v_r

    def expand(self, v: fem.Function) -> None:
        """``v = P v_r + g`` after a solve (nothing without periodic parts)."""
        if self.periodic is not None:
            self.periodic.expand(v)

    def wrap_points(self, x: npt.NDArray) -> tuple[npt.NDArray, npt.NDArray]:
        """Points ``(n, gdim)`` mapped into the domain across periodic sides, and the jumps.

        Without periodic parts: the points themselves and zero jumps.
        """
        if self.periodic is None:
            return x, np.zeros((x.shape[0], self.V.dofmap.index_map_bs))
        return self.periodic.wrap_points(x)

    def reduce_coupling(self, coo, side: str):
        """Coupling triplets with a velocity index (``side`` ``rows`` or ``cols``), reduced."""
        return coo if self.periodic is None else self.periodic.reduce_coo(coo, side)

    def _zero_mean(self) -> None:
        """The constraint ``int p dx = 0`` and its multiplier (a closed domain).

        With the velocity prescribed on the whole boundary the pressure is
        defined up to a constant; one more unknown ``r`` (owned by rank 0)
        with the row ``m^T p = 0``, ``m_k = int q_k dx``, and the column
        ``m r`` in the continuity rows fixes it. The prescribed velocity must
        then carry no net flux through the boundary (checked).

        Raises:
            ConfigError: If the prescribed velocity has a net flux.
        """
        fm, comm = self.mesh, self.mesh.comm
        # the periodic pairs carry no net flux: only the other parts count
        if self.lift is not None and (self._dirichlet_tags or not self._periodic_parts):
            n = ufl.FacetNormal(fm)
            ds = ufl.ds
            if self._periodic_parts:
                dsm = ufl.Measure("ds", domain=fm, subdomain_data=self.facet_tags)
                ds = dsm(tuple(self._dirichlet_tags))
            flux = comm.allreduce(
                fem.assemble_scalar(fem.form(ufl.inner(self.lift, n) * ds)), op=MPI.SUM
            )
            size = comm.allreduce(
                fem.assemble_scalar(fem.form(1.0 * ufl.ds(domain=fm))), op=MPI.SUM
            )
            scale = max(np.abs(self.lift.x.array).max(initial=0.0), 1e-300)
            scale = comm.allreduce(scale, op=MPI.MAX)
            if abs(flux) > 1e-8 * scale * size:
                raise ConfigError(
                    f"the prescribed velocity carries a net flux {flux:.3e} through the closed "
                    "fluid boundary: an incompressible flow cannot; make it zero or leave a part "
                    "free"
                )
        q = ufl.TestFunction(self.Q)
        m = dolfinx.fem.petsc.assemble_vector(fem.form(q * ufl.dx))
        m.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        imap = self.Q.dofmap.index_map
        nq = imap.size_local
        cols = imap.local_to_global(np.arange(nq, dtype=np.int32)).astype(np.int64)
        rows = np.zeros(nq, dtype=np.int64)
        vals = m.getArray(readonly=True)[:nq].copy()
        m.destroy()
        mine = 1 if comm.rank == 0 else 0
        lQ = assembly.layout(self.Q)
        self.mean_row = assembly.coo_matrix(comm, (rows, cols, vals), (mine, 1), lQ)
        self.mean_col = assembly.coo_matrix(comm, (cols, rows, vals), lQ, (mine, 1))
        self.r = PETSc.Vec().createMPI((mine, 1), comm=comm)
        self.r.set(0.0)
        self.zero_r = self.r.duplicate()
        self.zero_r.set(0.0)

    def _conditions(self, fluid: problem.Fluid) -> None:
        """Dirichlet conditions and boundary loads of the fluid from the problem's parts."""
        fm = self.mesh
        fdim = fm.topology.dim - 1
        gdim = fm.geometry.dim
        self.bcs: list[fem.DirichletBC] = []
        self.lift: fem.Function | None = None  # nonzero prescribed velocities, if any
        self._glob_sorted: tuple | None = None  # for prescribed()
        ds = ufl.Measure("ds", domain=fm, subdomain_data=self.facet_tags)
        loads = []
        self._load_constants = []
        natural = False
        self._periodic_parts: list[problem.Boundary] = []
        self._dirichlet_tags: list[int] = []
        for b in fluid.boundaries:
            c = b.condition
            facets = self.facet_tags.find(b.tag)
            if isinstance(c, (problem.NoSlip, problem.Velocity)):
                self._dirichlet_tags.append(int(b.tag))
            if isinstance(c, (problem.Periodic, problem.Paired)):
                self._periodic_parts.append(b)
            elif isinstance(c, problem.NoSlip):
                dofs = fem.locate_dofs_topological(self.V, fdim, facets)
                zero = np.zeros(gdim, dtype=default_scalar_type)
                self.bcs.append(fem.dirichletbc(zero, dofs, self.V))
            elif isinstance(c, problem.Velocity):
                g = fem.Function(self.V, name=f"velocity_{b.name}")
                if callable(c.value):
                    g.interpolate(c.value)
                else:
                    value = np.asarray(c.value, dtype=float).reshape(gdim, 1)
                    g.interpolate(lambda x, value=value: np.broadcast_to(value, (gdim, x.shape[1])))
                dofs = fem.locate_dofs_topological(self.V, fdim, facets)
                self.bcs.append(fem.dirichletbc(g, dofs))
                if self.lift is None:
                    self.lift = fem.Function(self.V, name="prescribed_velocity")
            elif isinstance(c, problem.Pressure):
                k = fem.Constant(fm, default_scalar_type(c.value))
                self._load_constants.append(k)
                loads.append(inlet_traction(self.V, k, ds(b.tag)))
                natural = True
            elif isinstance(c, problem.Traction):
                k = fem.Constant(fm, np.asarray(c.value, dtype=default_scalar_type))
                self._load_constants.append(k)
                loads.append(traction_load(self.V, k, ds(b.tag)))
                natural = True
            elif isinstance(c, problem.Free):
                natural = True
            else:
                raise ConfigError(f"boundary {b.name!r}: unknown condition {c!r}")
        self._mean_mass = None
        if fluid.mean_velocity is not None:
            self._pin_corner()
        #: every part prescribes the velocity: the pressure's constant is fixed by a mean
        self.closed = not natural
        if fluid.body_force is not None:
            f = fem.Constant(fm, np.asarray(fluid.body_force, dtype=default_scalar_type))
            self._load_constants.append(f)
            loads.append(body_load(self.V, f))
        self._L_v = fem.form(sum(loads[1:], loads[0])) if loads else None
        if self.lift is not None:
            for bc in self.bcs:  # the prescribed values on the Dirichlet dofs, zero elsewhere
                bc.set(self.lift.x.array)
            self.lift.x.scatter_forward()

    def _pin_corner(self) -> None:
        """Fix the constant velocity mode of an all-periodic domain: pin, then shift to the mean.

        The velocity at the node of smallest coordinates (the master corner of
        a bi-periodic box) is set to zero for the solve, and
        :meth:`fix_mean` then adds the constant that gives the declared mean
        (:attr:`fsi_dlm.spec.problem.Fluid.mean_velocity`). Exact: the reaction at
        the pinned node is the net force on the fluid, zero when the
        particles are free (their multipliers' net force vanishes), so the
        pinned solution solves the unpinned, singular system; a constant
        added to the velocity (and ``c dt`` to the free solids' increments)
        solves it too. Pinning a node without the shift would fix the frame
        to that node: a particle's disturbance flow there would move the
        particle (measured: a disk at the centre of a sliding frame drifted
        by 7e-4 in y in 0.2 shear times, on 16, 32 and 64 cells alike).
        """
        fm, comm = self.mesh, self.mesh.comm
        gdim = fm.geometry.dim
        n = fm.geometry.index_map().size_local
        lo = np.full(gdim, np.inf) if n == 0 else fm.geometry.x[:n, :gdim].min(axis=0)
        lo = allreduce_array(comm, lo, MPI.MIN)
        size = np.abs(fm.geometry.x).max(initial=1.0)
        tol = 1e-10 * max(size, 1.0)
        dofs = fem.locate_dofs_geometrical(
            self.V, lambda x: np.all(np.abs(x[:gdim] - lo[:, None]) < tol, axis=0)
        )
        if not comm.allreduce(int(dofs.size), op=MPI.SUM):
            raise ConfigError(f"mean_velocity: the corner {tuple(lo)} is no node of the fluid mesh")
        zero = np.zeros(gdim, dtype=default_scalar_type)
        self.bcs.append(fem.dirichletbc(zero, dofs, self.V))
        w = ufl.TestFunction(self.V)
        self._mean_mass = []
        for c in range(gdim):
            m = dolfinx.fem.petsc.assemble_vector(fem.form(w[c] * ufl.dx))
            m.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
            self._mean_mass.append(m)
        vol = fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=fm)))
        self._volume = comm.allreduce(vol, op=MPI.SUM)
        self._mean_target = np.asarray(self.spec.mean_velocity, dtype=float)

    def fix_mean(self, v: fem.Function) -> npt.NDArray | None:
        """Add the constant that gives ``v`` the declared mean; return the constant subtracted.

        None (nothing done) without :attr:`fsi_dlm.spec.problem.Fluid.mean_velocity`.
        """
        if self._mean_mass is None:
            return None
        mean = np.array([m.dot(v.x.petsc_vec) for m in self._mean_mass]) / self._volume
        c = mean - self._mean_target
        bs = self.V.dofmap.index_map_bs
        v.x.array.reshape(-1, bs)[:] -= c
        return c

    def _rhs(self) -> None:
        """The fluid's right-hand sides (loads, lifting of prescribed velocities)."""
        self.b_v = assembly.zero_vector(self.V)
        self.b_p = assembly.zero_vector(self.Q)
        bf = self.bcs
        if self._L_v is not None:
            dolfinx.fem.petsc.assemble_vector(self.b_v, self._L_v)
        if self.lift is not None:
            dolfinx.fem.petsc.apply_lifting(self.b_v, [self._a["vv"]], bcs=[bf])
            dolfinx.fem.petsc.apply_lifting(self.b_p, [self._a["pv"]], bcs=[bf])
            self.b_p.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        self.b_v.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(self.b_v, bf)

    def prescribed(self, index: npt.NDArray[np.int64], vals: npt.NDArray) -> npt.NDArray:
        """``vals`` times the prescribed velocity at the global velocity dofs ``index``.

        Zero where ``index`` is not a Dirichlet dof (or negative): the share of
        coupling entries whose fluid column is prescribed, for the lifting.
        """
        if self._glob_sorted is None:  # the local dofs' global indices, sorted (fixed)
            imap, bs = self.V.dofmap.index_map, self.V.dofmap.index_map_bs
            nloc = imap.size_local + imap.num_ghosts
            glob = (
                bs * imap.local_to_global(np.arange(nloc, dtype=np.int32))[:, None] + np.arange(bs)
            ).ravel()
            order = np.argsort(glob)
            self._glob_sorted = (order, glob[order])
        order, gsorted = self._glob_sorted
        gvals = self.lift.x.array[order]
        pos = np.clip(np.searchsorted(gsorted, index), 0, max(gsorted.size - 1, 0))
        ok = (index >= 0) & (gsorted[pos] == index)
        return np.where(ok, gvals[pos], 0.0) * vals
