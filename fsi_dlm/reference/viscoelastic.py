# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Steady body-fitted Oldroyd-B flow (DEVSS-G/SUPG, Newton, continuation in Wi).

The forms are :func:`fsi_dlm.forms.viscoelastic.oldroyd_b_residual`: P2 velocity,
P1 pressure (Taylor-Hood), P1 symmetric polymer stress ``tau`` and P1 velocity
gradient ``G`` (DEVSS-G), all continuous, one monolithic steady system solved by
Newton's method (PETSc SNES, exact Jacobian from ``ufl.derivative``, MUMPS LU),
with continuation in the Weissenberg number ``Wi = lambda U / R``. Why this
choice: the stress form is regular at ``Wi = 0`` (exactly Stokes there, see the
forms), the steady Newton solve converges in a few iterations per
continuation step at the moderate ``Wi`` (< 1) of the confined-cylinder
benchmark, and DEVSS-G/SUPG needs no compatibility between the stress and
velocity spaces. The log-conformation form (Fattal and Kupferman, JNNFM 123,
2004) pays off at higher ``Wi``; it is not implemented.

Boundary conditions (facet tags :data:`~fsi_dlm.reference.channel_meshes.INLET`,
``OUTLET``, ``WALL``, ``SYMMETRY``, ``CYLINDER`` of the meshes of
:mod:`fsi_dlm.reference.channel_meshes`):

* inlet: the parabolic velocity of mean ``U`` and the fully developed
  Poiseuille stress (:func:`poiseuille`), the only inflow boundary of the
  hyperbolic constitutive equation;
* wall, cylinder: no slip;
* symmetry: ``v_y = 0``, zero shear traction;
* outlet: ``v_y = 0`` and ``n . (-p I + 2 eta_s D(v)) n = 0`` (the polymer stress
  leaves freely, so that fully developed flow satisfies the condition exactly).

The drag is the consistent (variational) reaction: the momentum residual of the
unconstrained system at the x-velocity DOFs on the body (Giles, Larson, Levenstam
and Suli, 1997: it converges at the rate of the energy norm squared), with the
boundary integral of ``sigma n`` returned next to it as a check.
"""

import dataclasses
from collections.abc import Iterable, Sequence
from pathlib import Path

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from fsi_dlm.engine.solver_options import scoped_options
from fsi_dlm.forms.viscoelastic import oldroyd_b_residual, total_stress
from fsi_dlm.physics.conformation import ConformationMonitor, min_eigenvalues
from fsi_dlm.reference.channel_meshes import CYLINDER, INLET, OUTLET, SYMMETRY, WALL

__all__ = ["NEWTON_OPTIONS", "OldroydB", "SteadyOldroydB", "poiseuille"]

#: SNES Newton with MUMPS LU, under the solver's options prefix (never left set).
NEWTON_OPTIONS: dict[str, object] = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_rtol": 1e-10,
    "snes_atol": 1e-10,
    "snes_stol": 0.0,
    "snes_max_it": 25,
    "snes_divergence_tolerance": 1e6,
    "ksp_type": "preonly",
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
    "mat_mumps_icntl_7": 6,
    "mat_mumps_icntl_14": 100,
}


@dataclasses.dataclass(frozen=True)
class OldroydB:
    """An Oldroyd-B fluid in a channel flow of mean velocity ``U``.

    Attributes:
        eta_s: Solvent viscosity.
        eta_p: Polymer viscosity.
        U: Mean inflow velocity.
        H: Channel half-width (the inflow profile is ``1.5 U (1 - (y / H)^2)``).
        R: Length of the Weissenberg number ``Wi = lambda U / R``.
    """

    eta_s: float = 0.59
    eta_p: float = 0.41
    U: float = 1.0
    H: float = 2.0
    R: float = 1.0

    @property
    def eta(self) -> float:
        """Total viscosity ``eta_s + eta_p``."""
        return self.eta_s + self.eta_p

    @property
    def beta(self) -> float:
        """Viscosity ratio ``eta_s / eta``."""
        return self.eta_s / self.eta

    def relaxation_time(self, Wi: float) -> float:
        """``lambda = Wi R / U``."""
        return Wi * self.R / self.U


def poiseuille(
    y: npt.ArrayLike, fluid: OldroydB, Wi: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fully developed plane Poiseuille flow of an Oldroyd-B fluid (exact).

    The velocity is the Newtonian parabola ``u = 1.5 U (1 - (y/H)^2)``; the stress
    ``tau_xy = eta_p u'``, ``tau_xx = 2 lambda eta_p u'^2``, ``tau_yy = 0``.

    Returns:
        ``(u, tau_xx, tau_xy)`` at ``y``.
    """
    y = np.asarray(y, dtype=float)
    lam = fluid.relaxation_time(Wi)
    u = 1.5 * fluid.U * (1.0 - (y / fluid.H) ** 2)
    du = -3.0 * fluid.U * y / fluid.H**2
    return u, 2.0 * lam * fluid.eta_p * du**2, fluid.eta_p * du


class SteadyOldroydB:
    """Steady Oldroyd-B flow on a tagged channel mesh, by Newton and continuation in Wi.

    Attributes:
        W: The mixed space ``(v, p, tau, G)`` (P2 vector, P1, P1 symmetric, P1 tensor).
        u: The current solution (a function on ``W``).
        fluid: The fluid parameters.
        Wi: The Weissenberg number of ``u`` (None before the first solve).
        iterations: Newton iterations of each converged solve, ``(Wi, its)``.
    """

    def __init__(
        self,
        msh: dmesh.Mesh,
        facets: dmesh.MeshTags,
        fluid: OldroydB,
        prefix: str = "fsi_dlm_oldroydb_",
        alpha: float | None = None,
    ):
        """Set up the spaces, boundary conditions and the Newton solver.

        Args:
            msh: Triangle mesh of the fluid (its facet tags: ``facets``).
            facets: Facet tags (``INLET`` and ``OUTLET`` of
                :mod:`fsi_dlm.reference.channel_meshes` required; the others where present).
            fluid: Fluid parameters.
            prefix: PETSc options prefix of the SNES (and its KSP and PC).
            alpha: DEVSS viscosity (default ``eta_p``: exactly Stokes at Wi = 0).
        """
        self.fluid, self._prefix, self._facets = fluid, prefix, facets
        self.Wi: float | None = None
        self.iterations: list[tuple[float, int]] = []
        #: Every Newton solve that did not converge: ``Wi``, the SNES ``reason`` and the
        #: ``residuals`` (the function norm at each iteration) of that attempt.
        self.failures: list[dict] = []
        #: The SNES residual norms of the last solve (converged or not).
        self.residuals: list[float] = []
        #: Positive-definiteness of ``c = I + (lambda / eta_p) tau`` after each converged solve
        #: (:class:`fsi_dlm.physics.conformation.ConformationMonitor`, ``when`` = ``{"Wi": ..}``).
        self.monitor = ConformationMonitor(msh.comm, "body-fitted Oldroyd-B")
        cell = msh.basix_cell()
        el = [
            basix.ufl.element("Lagrange", cell, 2, shape=(2,)),
            basix.ufl.element("Lagrange", cell, 1),
            basix.ufl.element("Lagrange", cell, 1, shape=(2, 2), symmetry=True),
            basix.ufl.element("Lagrange", cell, 1, shape=(2, 2)),
        ]
        self.W = W = fem.functionspace(msh, basix.ufl.mixed_element(el))
        self.u = fem.Function(W, name="state")
        self._c = {
            k: fem.Constant(msh, PETSc.ScalarType(val))
            for k, val in (
                ("eta_s", fluid.eta_s),
                ("eta_p", fluid.eta_p),
                ("lam", 0.0),
                ("alpha", fluid.eta_p if alpha is None else alpha),
            )
        }
        ds = ufl.Measure("ds", domain=msh, subdomain_data=facets)
        # the longest edge of each cell (ufl.CellDiameter is affine-only)
        self._h = fem.Function(fem.functionspace(msh, ("DG", 0)), name="h")
        tdim = msh.topology.dim
        cells = np.arange(self._h.x.array.size, dtype=np.int32)
        self._h.x.array[:] = msh.h(tdim, cells)
        F = oldroyd_b_residual(
            ufl.split(self.u),
            ufl.TestFunctions(W),
            self._c["eta_s"],
            self._c["eta_p"],
            self._c["lam"],
            self._c["alpha"],
            ds(OUTLET),
            self._h,
        )
        self._F = F
        self._bcs = self._boundary_conditions()
        J = ufl.derivative(F, self.u, ufl.TrialFunction(W))
        self.problem = dolfinx.fem.petsc.NonlinearProblem(
            F, self.u, bcs=self._bcs, J=J, petsc_options_prefix=prefix
        )
        self._F_form = fem.form(F)
        self._drag_parts(ds)

    def _drag_parts(self, ds: ufl.Measure) -> None:
        """What :meth:`drag` needs: the body's owned x-velocity DOFs, the traction form."""
        W, msh = self.W, self.W.mesh
        fdim = msh.topology.dim - 1
        body = self._facets.find(CYLINDER)
        dofs = fem.locate_dofs_topological(W.sub(0).sub(0), fdim, body)
        n_owned = W.dofmap.index_map.size_local * W.dofmap.index_map_bs
        self._body_dofs = dofs[dofs < n_owned]
        v, p, tau, _ = ufl.split(self.u)
        n = ufl.FacetNormal(msh)
        traction = -ufl.dot(total_stress(v, p, tau, self._c["eta_s"]), n)[0] * ds(CYLINDER)
        self._traction_form = fem.form(traction)

    def _boundary_conditions(self) -> list[fem.DirichletBC]:
        W, facets, fluid = self.W, self._facets, self.fluid
        fdim = W.mesh.topology.dim - 1
        V, _ = W.sub(0).collapse()
        Vy, _ = W.sub(0).sub(1).collapse()
        T, _ = W.sub(2).collapse()
        inflow, zero_v, zero_y = fem.Function(V), fem.Function(V), fem.Function(Vy)
        inflow.interpolate(lambda x: np.vstack([poiseuille(x[1], fluid, 0.0)[0], 0.0 * x[0]]))
        self._inlet_stress = fem.Function(T)
        bcs = []

        def add(sub, space, value, tags) -> None:
            found = [facets.find(t) for t in tags]
            dofs = fem.locate_dofs_topological((sub, space), fdim, np.concatenate(found))
            bcs.append(fem.dirichletbc(value, dofs, sub))

        add(W.sub(0), V, inflow, [INLET])
        add(W.sub(0), V, zero_v, [WALL, CYLINDER])
        add(W.sub(0).sub(1), Vy, zero_y, [SYMMETRY, OUTLET])
        add(W.sub(2), T, self._inlet_stress, [INLET])
        return bcs

    def _set_wi(self, Wi: float) -> None:
        fluid = self.fluid
        self._c["lam"].value = fluid.relaxation_time(Wi)

        def stress(x: np.ndarray) -> np.ndarray:
            _, txx, txy = poiseuille(x[1], fluid, Wi)
            return np.vstack([txx, txy, txy, 0.0 * txx])

        self._inlet_stress.interpolate(stress)

    def solve(self, Wi: float) -> bool:
        """One Newton solve at ``Wi`` from the current state (restored on failure).

        Returns:
            Whether Newton converged.
        """
        saved = self.u.x.array.copy()
        self._set_wi(Wi)
        snes = self.problem.solver
        with scoped_options(self._prefix, NEWTON_OPTIONS):
            snes.setFromOptions()
            snes.setConvergenceHistory(length=int(NEWTON_OPTIONS["snes_max_it"]) + 1, reset=True)
            self.problem.solve()
        reason, its = snes.getConvergedReason(), snes.getIterationNumber()
        self.residuals = [float(r) for r in snes.getConvergenceHistory()[0]]
        ok = reason > 0 and bool(np.isfinite(self.u.x.array).all())
        ok = self.W.mesh.comm.allreduce(ok, op=MPI.LAND)
        if ok:
            self.Wi = Wi
            self.iterations.append((Wi, its))
            tau = self.u.sub(2).collapse()
            self.monitor.check(tau, float(self._c["lam"].value), self.fluid.eta_p, {"Wi": Wi})
        else:
            names = {
                v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)
            }
            self.failures.append(
                {"Wi": Wi, "reason": names.get(reason, str(reason)), "residuals": self.residuals}
            )
            self.u.x.array[:] = saved
            if self.Wi is not None:
                self._set_wi(self.Wi)
        return ok

    def continuation(
        self, targets: Iterable[float], min_step: float = 1e-3
    ) -> list[dict[str, float]]:
        """Solve at each ``Wi`` of ``targets`` in turn, halving the step where Newton fails.

        Args:
            targets: Weissenberg numbers (the first reached from the current state,
                or from rest at ``Wi = 0``).
            min_step: Smallest continuation step before giving up.

        Returns:
            Per target: ``Wi``, the drag ``Fx`` (reaction), ``Fx_integral`` and the
            Newton iterations of the last solve.

        Raises:
            RuntimeError: Newton failed with a step below ``min_step``.
        """
        results = []
        for target in targets:
            step = target - (0.0 if self.Wi is None else self.Wi)
            while self.Wi is None or abs(self.Wi - target) > 1e-14:
                base = 0.0 if self.Wi is None else self.Wi
                trial = target if abs(target - base) <= abs(step) + 1e-14 else base + step
                if not self.solve(trial):
                    step *= 0.5
                    if abs(step) < min_step:
                        raise RuntimeError(f"Oldroyd-B: Newton failed at Wi = {trial}")
            Fx, Fx_integral = self.drag()
            results.append(
                {"Wi": target, "Fx": Fx, "Fx_integral": Fx_integral, "its": self.iterations[-1][1]}
            )
        return results

    def drag(self) -> tuple[float, float]:
        """x-force of the fluid on the ``CYLINDER`` facets (this mesh's part of it).

        Returns:
            ``(reaction, integral)``: the consistent reaction, minus the momentum
            residual (no Dirichlet conditions applied) summed over the body's
            x-velocity DOFs, and ``-int sigma n . e_x ds`` (``n`` out of the fluid).
        """
        b = dolfinx.fem.petsc.assemble_vector(self._F_form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        comm = self.W.mesh.comm
        reaction = -comm.allreduce(float(np.sum(b.array_r[self._body_dofs])), op=MPI.SUM)
        b.destroy()
        integral = comm.allreduce(fem.assemble_scalar(self._traction_form), op=MPI.SUM)
        return reaction, float(integral)

    def fields(self) -> Sequence[fem.Function]:
        """Copies of ``(v, p, tau, G)`` on their own (collapsed) spaces."""
        return [self.u.sub(i).collapse() for i in range(4)]

    def write_fields(self, path: Path) -> None:
        """The current state (``v``, ``p``, ``tau``, and ``c``'s least eigenvalue) to XDMF.

        XDMF carries Lagrange fields of the mesh's geometry degree only (2 on the
        curved cylinder meshes, 1 on the straight channel's,
        :func:`~fsi_dlm.reference.channel_meshes.channel_mesh`), so each field is
        interpolated into that degree (exact for P1 ``p`` and ``tau`` on a degree-2
        mesh): ``velocity`` (vector), ``pressure``, ``polymer_stress`` (the 3x3 tensor
        ``[[xx, xy, 0], [xy, yy, 0], [0, 0, 0]]`` that ParaView reads),
        ``conformation_min_eigenvalue`` (of ``c = I + (lambda / eta_p) tau``); time
        stamp: the current ``Wi``.

        Note:
            Collective.
        """
        from dolfinx.io import XDMFFile

        msh = self.W.mesh
        deg = msh.geometry.cmaps[0].degree
        cell = msh.basix_cell()
        v, p, tau, _ = self.fields()
        out = []
        for name, src, shape in (("velocity", v, (2,)), ("pressure", p, ())):
            f = fem.Function(fem.functionspace(msh, ("Lagrange", deg, shape)), name=name)
            f.interpolate(src)
            out.append(f)
        sym = fem.Function(
            fem.functionspace(
                msh, basix.ufl.element("Lagrange", cell, deg, shape=(2, 2), symmetry=True)
            )
        )
        sym.interpolate(tau)
        full = fem.Function(
            fem.functionspace(msh, ("Lagrange", deg, (3, 3))), name="polymer_stress"
        )
        if not np.array_equal(full.function_space.dofmap.list, sym.function_space.dofmap.list):
            raise RuntimeError("the full and symmetric tensor spaces number nodes differently")
        t = sym.x.array.reshape(-1, 3)
        full.x.array.reshape(-1, 9)[:, [0, 1, 3, 4]] = t[:, [0, 1, 1, 2]]
        lam, eta_p = float(self._c["lam"].value), self.fluid.eta_p
        s = lam / eta_p if eta_p > 0.0 else 0.0
        eig = fem.Function(out[1].function_space, name="conformation_min_eigenvalue")
        eig.x.array[:] = min_eigenvalues(1.0 + s * t[:, 0], s * t[:, 1], 1.0 + s * t[:, 2])
        time = 0.0 if self.Wi is None else float(self.Wi)
        with XDMFFile(msh.comm, str(path), "w") as xdmf:
            xdmf.write_mesh(msh)
            for f in [*out, full, eig]:
                xdmf.write_function(f, time)

    def drag_coefficient(self, half: bool) -> tuple[float, float]:
        """``K = F_x / (eta U)`` (reaction, integral), doubled on a half mesh."""
        scale = (2.0 if half else 1.0) / (self.fluid.eta * self.fluid.U)
        return tuple(scale * f for f in self.drag())
