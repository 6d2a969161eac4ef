# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Measurements toward the iterative solver: an augmented-Lagrangian block preconditioner.

Not a solver of the engine (``--solver`` has no ``al`` yet): this script takes
the engine's own assembled system of the steady channel-bar (flat AIJ,
:meth:`fsi_dlm.engine.solver.DLMSolver.system`) and solves it with FGMRES and
an upper block-triangular preconditioner over the fields ``(v, p, u_s + p_s,
lambda)``, to measure how the iterations depend on the mesh, the set and the
augmentation parameters before the solver is designed into the engine:

* the system is augmented consistently, ``A_vv + g1 G M_p^-1 G^T + g2 N^T W^-1 N``
  in the velocity block and the matching right-hand side (``M_p``: the DPC1
  pressure mass, block-diagonal, inverted cell by cell; ``W = diag(N N^T)``,
  ``N`` the velocity rows of the multiplier constraints);
* ``lambda = -g2 W^-1 r_lambda`` (``W / g2`` for the multiplier Schur complement;
  ``W`` itself when ``g2 = 0``), ``p = -(eta + g1) M_p^-1 r_p``,
  ``v = K_g^-1 (r_v - G p - N^T lambda)`` by ``--inner`` (``gamg``: GAMG with the
  rigid-body near-null space, Chebyshev/Jacobi smoothing, as one V-cycle
  (``--inner-its 0``) or CG to ``--inner-rtol``; ``lu``: exact), the solid block
  ``(u_s, p_s)`` by MUMPS.

Usage (from the repository root)::

    .venv/bin/python benchmarks/al_preconditioner.py --fluid 40 80 160 --set D_V B_V \\
        --gammas 100,10000 --inner lu
    .venv/bin/python benchmarks/al_preconditioner.py --fluid 40 80 --gammas 10,1000 \\
        --inner gamg --inner-its 200 --inner-rtol 1e-2

Each line: iterations, the mean inner iterations per application, seconds, and
the relative difference from a MUMPS solve of the same (unaugmented) system.
Serial only. The results and what they mean are in ``benchmarks/README.md``
("Toward the iterative solver").
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py)

# isort: split
from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

import dolfinx.fem.petsc
import ufl
from dolfinx import fem
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.problems import Parameters

COMM = MPI.COMM_WORLD


def _index_sets(A: PETSc.Mat, offsets: np.ndarray) -> list[PETSc.IS]:
    """The flat index sets of the blocks ``v, p, u_s, p_s, lambda`` (one solid)."""
    start = A.getOwnershipRange()[0]
    return [
        PETSc.IS().createGeneral(np.arange(start + a, start + b, dtype=np.int32), comm=COMM)
        for a, b in itertools.pairwise(offsets)
    ]


def _inverse_pressure_mass(Q: fem.FunctionSpace) -> PETSc.Mat:
    """``M_p^-1`` of the DPC1 pressure: block-diagonal, one dense block per cell (serial)."""
    p, q = ufl.TrialFunction(Q), ufl.TestFunction(Q)
    Mp = dolfinx.fem.petsc.assemble_matrix(fem.form(p * q * ufl.dx))
    Mp.assemble()
    dofs = Q.dofmap.list
    inv = PETSc.Mat().createAIJ(Mp.getSizes(), nnz=dofs.shape[1], comm=COMM)
    inv.setUp()
    for cell in dofs.astype(np.int32):
        inv.setValues(cell, cell, np.linalg.inv(Mp.getValues(cell, cell)).ravel())
    inv.assemble()
    Mp.destroy()
    return inv


def _near_null_space(V: fem.FunctionSpace, K: PETSc.Mat) -> PETSc.NullSpace:
    """Translations and the rotation of the vector Q2 space, orthonormalised."""
    x = V.tabulate_dof_coordinates()[: K.getLocalSize()[0] // 2, :2]
    modes = []
    for m in range(3):
        w = K.createVecLeft()
        a = w.getArray().reshape(-1, 2)
        if m < 2:
            a[:, m] = 1.0
        else:
            a[:, 0], a[:, 1] = -x[:, 1], x[:, 0]
        for prev in modes:
            w.axpy(-w.dot(prev), prev)
        w.normalize()
        modes.append(w)
    return PETSc.NullSpace().create(vectors=modes)


class BlockTriangular:
    """The upper block-triangular AL preconditioner (a petsc4py ``PC`` of type python)."""

    def __init__(self, A, sets, Minv, Winv, g1, g2, eta, inner):
        self.v, self.p, u, q, self.lam = sets
        self.us = PETSc.IS().createGeneral(np.concatenate([u.getIndices(), q.getIndices()]))
        self.G = A.createSubMatrix(self.v, self.p)
        self.N_T = A.createSubMatrix(self.v, self.lam)
        self.solid_lam = A.createSubMatrix(self.us, self.lam)
        self.Minv, self.Winv, self.g1, self.g2, self.eta = Minv, Winv, g1, g2, eta
        self.kv = inner
        self.ks = PETSc.KSP().create(COMM)
        self.ks.setOperators(A.createSubMatrix(self.us, self.us))
        self.ks.setType("preonly")
        self.ks.getPC().setType("lu")
        self.ks.getPC().setFactorSolverType("mumps")
        self.inner_its: list[int] = []

    def apply(self, pc, r, z):
        """``z = P^-1 r``: lambda, p, then v, then the solid."""
        rl, rp, rv, rs = (r.getSubVector(s) for s in (self.lam, self.p, self.v, self.us))
        zl, zp, zv, zs = (z.getSubVector(s) for s in (self.lam, self.p, self.v, self.us))
        zl.pointwiseMult(rl, self.Winv)
        zl.scale(-(self.g2 if self.g2 else 1.0))
        self.Minv.mult(rp, zp)
        zp.scale(-(self.eta + self.g1))
        t, s = rv.copy(), rv.duplicate()
        self.G.mult(zp, s)
        t.axpy(-1.0, s)
        self.N_T.mult(zl, s)
        t.axpy(-1.0, s)
        self.kv.solve(t, zv)
        self.inner_its.append(self.kv.getIterationNumber())
        ts, ss = rs.copy(), rs.duplicate()
        self.solid_lam.mult(zl, ss)
        ts.axpy(-1.0, ss)
        self.ks.solve(ts, zs)
        for sub, iset in zip((rl, rp, rv, rs), (self.lam, self.p, self.v, self.us), strict=True):
            r.restoreSubVector(iset, sub)
        for sub, iset in zip((zl, zp, zv, zs), (self.lam, self.p, self.v, self.us), strict=True):
            z.restoreSubVector(iset, sub)
        for vec in (t, s, ts, ss):
            vec.destroy()


def _augmented(A, b, sets, Minv, Winv, g1, g2):
    """``(A_aug, b_aug, K_g)``: the augmented system and its velocity block."""
    v, p, _, _, lam = sets
    Avv = A.createSubMatrix(v, v)
    G, GT = A.createSubMatrix(v, p), A.createSubMatrix(p, v)
    NT, N = A.createSubMatrix(v, lam), A.createSubMatrix(lam, v)
    extra = Avv.duplicate(copy=False)
    extra.zeroEntries()
    b_v = b.getSubVector(v)
    corr = b_v.duplicate()
    corr.set(0.0)
    if g1:
        extra.axpy(g1, G.matMult(Minv).matMult(GT), PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        bp, t, mb = b.getSubVector(p), G.createVecLeft(), Minv.createVecLeft()
        Minv.mult(bp, mb)
        G.mult(mb, t)
        corr.axpy(g1, t)
        b.restoreSubVector(p, bp)
    if g2:
        scaled = NT.copy()
        scaled.diagonalScale(None, Winv)
        extra.axpy(g2, scaled.matMult(N), PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        bl, t = b.getSubVector(lam), NT.createVecLeft()
        w = bl.copy()
        w.pointwiseMult(bl, Winv)
        NT.mult(w, t)
        corr.axpy(g2, t)
        b.restoreSubVector(lam, bl)
    b.restoreSubVector(v, b_v)
    Kg = Avv.copy()
    Kg.axpy(1.0, extra, PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    A_aug = A.copy()
    A_aug.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
    rows = v.getIndices()
    ai, aj, av = extra.getValuesCSR()
    for i, row in enumerate(rows):
        cols = rows[aj[ai[i] : ai[i + 1]]]
        if len(cols):
            A_aug.setValues([row], cols, av[ai[i] : ai[i + 1]], addv=PETSc.InsertMode.ADD_VALUES)
    A_aug.assemble()
    b_aug = b.copy()
    bva = b_aug.getSubVector(v)
    bva.axpy(1.0, corr)
    b_aug.restoreSubVector(v, bva)
    return A_aug, b_aug, Kg


def _inner_solver(Kg, V, args) -> PETSc.KSP:
    ksp = PETSc.KSP().create(COMM)
    ksp.setOperators(Kg)
    ksp.setOptionsPrefix("al_v_")
    opts = PETSc.Options()
    if args.inner == "lu":
        opts["al_v_ksp_type"], opts["al_v_pc_type"] = "preonly", "lu"
        opts["al_v_pc_factor_mat_solver_type"] = "mumps"
    else:
        Kg.setBlockSize(2)
        Kg.setNearNullSpace(_near_null_space(V, Kg))
        opts["al_v_ksp_type"] = "cg" if args.inner_its else "preonly"
        opts["al_v_ksp_max_it"] = max(args.inner_its, 1)
        opts["al_v_ksp_rtol"] = args.inner_rtol
        opts["al_v_pc_type"] = "gamg"
        opts["al_v_mg_levels_ksp_type"] = "chebyshev"
        opts["al_v_mg_levels_pc_type"] = "jacobi"
        opts["al_v_mg_levels_ksp_chebyshev_esteig_steps"] = 10
        opts["al_v_pc_gamg_threshold"] = 0.01
    ksp.setFromOptions()
    ksp.setUp()
    return ksp


def measure(n: int, set_: str, g1: float, g2: float, args) -> dict:
    """One case: the steady channel-bar at F(n x n), S(n/10 x n/2)."""
    solid = f"{max(n // 10, 1)}x{n // 2}"
    params = Parameters(fluid=f"{n}x{n}", solid=solid, steady=True, set=set_).validate()
    solver = DLMSolver(params, COMM)
    solver.update_coupling()
    A, b = solver.system(True)
    sets = _index_sets(A, solver.linear.layout.offsets)
    Minv = _inverse_pressure_mass(solver.Q)
    N = A.createSubMatrix(sets[4], sets[0])
    W = N.matMult(A.createSubMatrix(sets[0], sets[4])).getDiagonal()
    W.getArray()[W.getArray() == 0.0] = 1.0  # the unused (identity) multiplier rows
    Winv = W.copy()
    Winv.reciprocal()
    A_aug, b_aug, Kg = _augmented(A, b, sets, Minv, Winv, g1, g2)
    t0 = time.perf_counter()
    inner = _inner_solver(Kg, solver.V, args)
    pc_ctx = BlockTriangular(A_aug, sets, Minv, Winv, g1, g2, 1.0, inner)
    ksp = PETSc.KSP().create(COMM)
    ksp.setOperators(A_aug)
    ksp.setType("fgmres")
    ksp.setGMRESRestart(200)
    ksp.setTolerances(rtol=args.rtol, max_it=400)
    ksp.getPC().setType("python")
    ksp.getPC().setPythonContext(pc_ctx)
    x = b_aug.duplicate()
    ksp.solve(b_aug, x)
    seconds = time.perf_counter() - t0
    lu = PETSc.KSP().create(COMM)
    lu.setOperators(A)
    lu.setType("preonly")
    lu.getPC().setType("lu")
    lu.getPC().setFactorSolverType("mumps")
    y = b.duplicate()
    t0 = time.perf_counter()
    lu.solve(b, y)
    lu_seconds = time.perf_counter() - t0
    d = x.copy()
    d.axpy(-1.0, y)
    solver.close()
    return {
        "fluid": n,
        "set": set_,
        "g1": g1,
        "g2": g2,
        "inner": args.inner,
        "unknowns": A.getSize()[0],
        "iterations": ksp.getIterationNumber(),
        "converged_reason": ksp.getConvergedReason(),
        "inner_mean": float(np.mean(pc_ctx.inner_its)) if pc_ctx.inner_its else 0.0,
        "seconds": seconds,
        "lu_seconds": lu_seconds,
        "rel_diff_lu": d.norm() / y.norm(),
    }


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fluid", type=int, nargs="+", default=[40, 80])
    parser.add_argument("--set", nargs="+", default=["D_V"], choices=["B_V", "D_V", "B_SV", "D_SV"])
    parser.add_argument("--gammas", nargs="+", default=["10,1000"], help="g1,g2 pairs")
    parser.add_argument("--inner", choices=["gamg", "lu"], default="gamg")
    parser.add_argument("--inner-its", type=int, default=0, help="CG iterations (0: one V-cycle)")
    parser.add_argument("--inner-rtol", type=float, default=1e-2)
    parser.add_argument("--rtol", type=float, default=1e-10)
    parser.add_argument("--output", type=Path, help="write the records here (JSON)")
    args = parser.parse_args()
    if COMM.size > 1:
        parser.error("serial only")
    records = []
    for set_ in args.set:
        for pair in args.gammas:
            g1, g2 = (float(g) for g in pair.split(","))
            for n in args.fluid:
                r = measure(n, set_, g1, g2, args)
                records.append(r)
                print(
                    f"F{n} {set_} g1={g1:g} g2={g2:g} {args.inner}: {r['iterations']} its "
                    f"(reason {r['converged_reason']}), inner {r['inner_mean']:.1f}, "
                    f"{r['seconds']:.2f} s (LU {r['lu_seconds']:.2f} s), "
                    f"rel. diff. from LU {r['rel_diff_lu']:.1e}, {r['unknowns']} unknowns",
                    flush=True,
                )
    if args.output:
        args.output.write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
