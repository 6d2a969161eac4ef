# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Drag factor K of the Oldroyd-B confined-cylinder benchmark, with mesh convergence.

Cylinder of radius R = 1 midway in a channel of half-width 2R (blockage 0.5),
beta = 0.59, eta = 1, U = 1, inlet and outlet 20R from the centre, the upper half
meshed (symmetry). ``K = F_x / (eta U)`` for Wi = lambda U / R = 0, 0.1, ..., 0.6
by continuation on each of the meshes ``--h`` (mesh size at the cylinder; 10 h
far away, 2 h in the wake), solved by :class:`fsi_dlm.reference.viscoelastic.SteadyOldroydB`
(DEVSS-G/SUPG, P2-P1-P1-P1, Newton). Per Wi, with three meshes halving h, the
observed order and the Richardson extrapolation of K are written too.

    mpirun -n 2 .venv/bin/python benchmarks/confined_cylinder.py [--h 0.08 0.04 0.02]

Writes ``benchmarks/confined_cylinder.json`` (``--output`` to change), after each mesh.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import argparse
import json
import math
import time
from pathlib import Path

from mpi4py import MPI

from fsi_dlm.reference.channel_meshes import confined_cylinder_mesh
from fsi_dlm.reference.viscoelastic import OldroydB, SteadyOldroydB

HERE = Path(__file__).resolve().parent
K_NEWTONIAN = 132.36  # Newtonian drag factor of this geometry (blockage 0.5)


def run_mesh(h: float, wis: list[float], comm: MPI.Comm) -> dict:
    """K at each Wi of ``wis`` (continuation) on the mesh of cylinder size ``h``."""
    t0 = time.perf_counter()
    msh, facets = confined_cylinder_mesh(comm, h)
    solver = SteadyOldroydB(msh, facets, OldroydB(eta_s=0.59, eta_p=0.41, U=1.0, H=2.0, R=1.0))
    rows = []
    for Wi in wis:
        t = time.perf_counter()
        solver.continuation([Wi])
        K, K_integral = solver.drag_coefficient(half=True)
        rows.append(
            {
                "Wi": Wi,
                "K": K,
                "K_integral": K_integral,
                "newton_iterations": solver.iterations[-1][1],
                "seconds": time.perf_counter() - t,
            }
        )
        if comm.rank == 0:
            print(
                f"  h = {h:g}  Wi = {Wi:.2f}  K = {K:.4f}  (integral {K_integral:.4f})", flush=True
            )
    W = solver.W
    return {
        "h_cylinder": h,
        "h_far": min(10 * h, 1.0),
        "h_wake": 2 * h,
        "cells": msh.topology.index_map(2).size_global,
        "dofs": W.dofmap.index_map.size_global * W.dofmap.index_map_bs,
        "seconds": time.perf_counter() - t0,
        "results": rows,
    }


def extrapolate(meshes: list[dict]) -> list[dict]:
    """Per Wi, from the three finest meshes (halving h): observed order and Richardson K."""
    if len(meshes) < 3:
        return []
    out = []
    a, b, c = meshes[-3:]
    for ra, rb, rc in zip(a["results"], b["results"], c["results"], strict=True):
        d1, d2 = ra["K"] - rb["K"], rb["K"] - rc["K"]
        ratio = a["h_cylinder"] / b["h_cylinder"]
        p = math.log(abs(d1 / d2)) / math.log(ratio) if d1 * d2 > 0 else None
        K_ext = rc["K"] - d2 / (ratio**p - 1) if p else None
        out.append({"Wi": rc["Wi"], "order": p, "K_extrapolated": K_ext})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.08, 0.04, 0.02])
    parser.add_argument("--wi", type=float, nargs="+", default=[0.1 * i for i in range(7)])
    parser.add_argument("--output", type=Path, default=HERE / "confined_cylinder.json")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    wis = [round(w, 10) for w in args.wi]
    data = {
        "problem": "Oldroyd-B confined cylinder, blockage 0.5, beta = 0.59, half channel",
        "formulation": "DEVSS-G/SUPG, P2-P1-P1(tau)-P1(G), steady Newton, continuation in Wi",
        "drag": "K = 2 F_x / (eta U) (half mesh); K: consistent reaction; K_integral: int sigma n",
        "K_newtonian_reference": K_NEWTONIAN,
        "processes": comm.size,
        "meshes": [],
    }
    for h in args.h:
        data["meshes"].append(run_mesh(h, wis, comm))
        data["extrapolated"] = extrapolate(data["meshes"])
        if comm.rank == 0:
            args.output.write_text(json.dumps(data, indent=2) + "\n")
    if comm.rank == 0:
        print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
