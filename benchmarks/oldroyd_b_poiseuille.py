# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Oldroyd-B plane Poiseuille flow against the exact solution, with rates under refinement.

Channel ``[0, 1] x [-1, 1]`` (structured crossed triangles, ``ny`` cells across,
``ny / 8`` along), beta = 0.59 (eta_s = 0.59, eta_p = 0.41), mean velocity U = 1,
``Wi = lambda U / H`` with H = 1. Inflow: the parabola and its exact stress; no slip
on the walls; the solver's outlet condition. Exact (fully developed):
``u = 1.5 U (1 - y^2)``, ``tau_xy = eta_p u'``, ``tau_xx = 2 lambda eta_p u'^2``,
``tau_yy = 0``. Solved by :class:`fsi_dlm.reference.viscoelastic.SteadyOldroydB` (DEVSS-G/SUPG,
P2-P1-P1-P1, Newton, continuation 0 -> 0.5 -> 1). Per mesh and Wi: relative L2
errors of the velocity and of the polymer stress (and of each stress component,
relative to the L2 norm of the whole exact stress), and the observed rates
between successive meshes.

    .venv/bin/python benchmarks/oldroyd_b_poiseuille.py [--ny 20 40 80 160]

Writes ``benchmarks/oldroyd_b_poiseuille.json`` (``--output`` to change).
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import argparse
import itertools
import json
import math
import time
from pathlib import Path

from mpi4py import MPI

import ufl
from dolfinx import fem
from fsi_dlm.reference.channel_meshes import channel_mesh
from fsi_dlm.reference.viscoelastic import OldroydB, SteadyOldroydB

HERE = Path(__file__).resolve().parent
FLUID = OldroydB(eta_s=0.59, eta_p=0.41, U=1.0, H=1.0, R=1.0)


def _norm(expr, msh) -> float:
    dx = ufl.dx(domain=msh, metadata={"quadrature_degree": 8})
    local = fem.assemble_scalar(fem.form(ufl.inner(expr, expr) * dx))
    return math.sqrt(msh.comm.allreduce(local, op=MPI.SUM))


def errors(ny: int, wis: list[float], comm: MPI.Comm) -> dict:
    """Relative L2 errors at each Wi of ``wis`` (continuation), ``ny`` cells across."""
    t0 = time.perf_counter()
    msh, facets = channel_mesh(comm, 1.0, FLUID.H, max(ny // 8, 1), ny)
    solver = SteadyOldroydB(msh, facets, FLUID)
    y = ufl.SpatialCoordinate(msh)[1]
    rows = []
    for Wi in wis:
        solver.continuation([Wi])
        v, _, tau, _ = solver.fields()
        lam, eta_p = FLUID.relaxation_time(Wi), FLUID.eta_p
        du = -3.0 * FLUID.U * y / FLUID.H**2
        v_ex = ufl.as_vector([1.5 * FLUID.U * (1 - (y / FLUID.H) ** 2), 0 * y])
        tau_ex = ufl.as_matrix([[2 * lam * eta_p * du**2, eta_p * du], [eta_p * du, 0 * y]])
        n_tau = _norm(tau_ex, msh)
        rows.append(
            {
                "Wi": Wi,
                "velocity": _norm(v - v_ex, msh) / _norm(v_ex, msh),
                "stress": _norm(tau - tau_ex, msh) / n_tau,
                "tau_xx": _norm(tau[0, 0] - tau_ex[0, 0], msh) / n_tau,
                "tau_xy": _norm(tau[0, 1] - tau_ex[0, 1], msh) / n_tau,
                "tau_yy": _norm(tau[1, 1], msh) / n_tau,
                "newton_iterations": solver.iterations[-1][1],
            }
        )
    W = solver.W
    return {
        "ny": ny,
        "h": 2.0 * FLUID.H / ny,
        "cells": msh.topology.index_map(2).size_global,
        "dofs": W.dofmap.index_map.size_global * W.dofmap.index_map_bs,
        "seconds": time.perf_counter() - t0,
        "results": rows,
    }


def rates(meshes: list[dict]) -> list[dict]:
    """Observed orders between successive meshes, per Wi and error."""
    out = []
    for a, b in itertools.pairwise(meshes):
        ratio = math.log(a["h"] / b["h"])
        for ra, rb in zip(a["results"], b["results"], strict=True):
            row = {"ny": [a["ny"], b["ny"]], "Wi": ra["Wi"]}
            for key in ("velocity", "stress", "tau_xx", "tau_xy"):
                row[key] = math.log(ra[key] / rb[key]) / ratio
            out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ny", type=int, nargs="+", default=[20, 40, 80, 160])
    parser.add_argument("--wi", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--output", type=Path, default=HERE / "oldroyd_b_poiseuille.json")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    data = {
        "problem": "Oldroyd-B Poiseuille flow, [0,1] x [-1,1], beta = 0.59, Wi = lambda U / H",
        "formulation": "DEVSS-G/SUPG, P2-P1-P1(tau)-P1(G), steady Newton, continuation in Wi",
        "errors": "relative L2; stress components relative to the L2 norm of the exact stress",
        "processes": comm.size,
        "meshes": [],
    }
    for ny in args.ny:
        data["meshes"].append(errors(ny, args.wi, comm))
        data["rates"] = rates(data["meshes"])
        if comm.rank == 0:
            for r in data["meshes"][-1]["results"]:
                print(
                    f"ny = {ny:4d}  Wi = {r['Wi']:.2f}  velocity {r['velocity']:.3e}  "
                    f"stress {r['stress']:.3e}",
                    flush=True,
                )
            args.output.write_text(json.dumps(data, indent=2) + "\n")
    if comm.rank == 0:
        print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
