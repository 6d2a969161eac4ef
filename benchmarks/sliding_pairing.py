# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The two pairings of the sliding top/bottom of ``shear-frame``: mortar against nodal.

For each ``--sliding-pairing`` (``mortar``, ``nodal``):

* the empty frame (1 x 1, F(8x8) and F(32x32), gamma = 0.5): the largest
  nodal error against the linear shear ``(gamma y, 0)`` (exact, analytic) at
  the shifts 0, 0.3 L, 0.77 L, and ``eta_eff`` (exactly ``eta``);
* a stiff disk crossing the top (radius 0.1, E = 3e3: Ca = 1e-3, at (0, 0.3)
  in the frame drifting up at 0.5, ``--drift``, so the flow far from it is
  ``(gamma y, 0.5)``; F(32x32), dt = 0.02, 40 steps: its centroid crosses
  ``y = H/2`` at t = 0.4): at every step the largest jump of the velocity
  across the sliding boundary (``fsi_dlm.fem.pairing.trace_jump``: at the top
  nodes, and at 10 points inside each top edge), and the centroid and its
  velocity (finite differences) against the undisturbed flow at the centroid
  at the start of the step (the geometry is explicit), ``(gamma y_c,
  drift)``: the disk's velocity in the sheared periodic lattice of its images
  (each disk of the lattice is a centre of symmetry of the flow, so it moves
  with the imposed flow at its centre).

    .venv/bin/python benchmarks/sliding_pairing.py [--fluid 32x32] [--steps 40]

Writes ``benchmarks/sliding_pairing_results.json`` (``--output`` to change).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import argparse
import json
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.diagnostics.bulk import bulk_stress
from fsi_dlm.diagnostics.particles import measure
from fsi_dlm.engine.solver import DLMSolver

HERE = Path(__file__).resolve().parent


def top_jump(solver, per_edge: int = 10) -> tuple[float, float]:
    """The largest velocity jump across the sliding top of the frame as last solved."""
    return solver.fluid.periodic.sliding_jump(solver.v, per_edge)


def linear_shear(pairing: str, cells: tuple[int, int]) -> dict:
    """The empty frame at the three shifts: nodal error, |p|, eta_eff and the trace jumps."""
    gamma = 0.5
    p = Parameters(
        problem="shear-frame",
        fluid=cells,
        particles=0,
        shear_rate=gamma,
        sliding_pairing=pairing,
    ).validate()
    solver = DLMSolver(p, MPI.COMM_WORLD)
    out = []
    for fraction in (0.0, 0.3, 0.77):
        solver.t = fraction / gamma
        solver.update_coupling()
        solver.solve(False)
        V = solver.V
        n = V.dofmap.index_map.size_local
        xy = V.tabulate_dof_coordinates()[:n]
        u = solver.v.x.array[: 2 * n].reshape(n, 2)
        err = np.abs(u - np.c_[gamma * xy[:, 1], 0 * xy[:, 1]]).max(initial=0.0)
        sigma = bulk_stress(solver)
        at_nodes, between = top_jump(solver)
        out.append(
            {
                "shift": fraction,
                "max_error": solver.comm.allreduce(err, op=MPI.MAX),
                "max_abs_p": solver.comm.allreduce(
                    np.abs(solver.p.x.array).max(initial=0.0), op=MPI.MAX
                ),
                "eta_eff": float(sigma[0, 1] / gamma),
                "jump_at_nodes": at_nodes,
                "jump_between_nodes": between,
            }
        )
    solver.close()
    return {"pairing": pairing, "cells": list(cells), "shifts": out}


def crossing(pairing: str, fluid: tuple[int, int], steps: int, drift: float = 0.5) -> dict:
    """The stiff disk crossing the top: per step the jumps, centroid and velocity."""
    dt = 0.02
    p = Parameters(
        problem="shear-frame",
        fluid=fluid,
        particles=1,
        radius=0.1,
        center_y=0.3,
        E=3e3,
        dt=dt,
        t_end=steps * dt,
        drift=drift,
        sliding_pairing=pairing,
    ).validate()
    solver = DLMSolver(p, MPI.COMM_WORLD)
    rec = {"t": [], "jump_at_nodes": [], "jump_between_nodes": [], "centroid": []}
    rec["centroid"].append(list(measure(solver.solids[0].u)["centroid"]))
    rec["t"].append(0.0)

    def on_step(s, step, tc):
        a, b = top_jump(s)
        rec["t"].append(float(s.t))
        rec["jump_at_nodes"].append(a)
        rec["jump_between_nodes"].append(b)
        rec["centroid"].append(list(measure(s.solids[0].u)["centroid"]))

    result = solver.run(on_step=on_step)
    solver.close()
    t = np.asarray(rec["t"])
    c = np.asarray(rec["centroid"])
    vel = np.diff(c, axis=0) / np.diff(t)[:, None]
    # (gamma y_c, drift), gamma = 1, at the centroid at the start of the step: the particle's
    # points and the coupling are those of the start of the step (explicit geometry)
    flow = np.c_[1.0 * c[:-1, 1], np.full(c.shape[0] - 1, drift)]
    dev = vel - flow
    rec["velocity"] = vel.tolist()
    rec["velocity_minus_flow"] = dev.tolist()
    top = 0.5  # the frame's top, H / 2
    k = int(np.searchsorted(c[:, 1], top))  # first recorded centroid above the top
    change = np.abs(np.diff(dev, axis=0)).max(axis=1)  # step-to-step change of dev
    straddles = np.abs(c[1:, 1] - top) < 0.1  # the disk (radius 0.1) cuts the top
    jn, jb = np.asarray(rec["jump_at_nodes"]), np.asarray(rec["jump_between_nodes"])
    rec["summary"] = {
        "converged": result.converged,
        "steps": result.steps,
        "max_jump_at_nodes": float(np.max(rec["jump_at_nodes"])),
        "max_jump_between_nodes": float(np.max(rec["jump_between_nodes"])),
        "max_velocity_minus_flow": float(np.abs(dev).max()),
        "crossing_step": k,
        "velocity_minus_flow_before_crossing": dev[k - 2].tolist() if k >= 2 else None,
        "velocity_minus_flow_across": dev[k - 1].tolist() if k >= 1 else None,
        "velocity_minus_flow_after_crossing": dev[k].tolist() if k < dev.shape[0] else None,
        "jump_at_nodes_straddling": float(jn[straddles].max(initial=0.0)),
        "jump_at_nodes_clear": float(jn[~straddles].max(initial=0.0)),
        "jump_between_straddling": float(jb[straddles].max(initial=0.0)),
        "jump_between_clear": float(jb[~straddles].max(initial=0.0)),
        "dev_change_across": float(change[k - 2 : k].max()) if k >= 2 else None,
        "dev_change_max_elsewhere": float(
            np.delete(change, np.arange(max(k - 2, 0), k)).max(initial=0.0)
        ),
        "dev_change_median": float(np.median(change)),
    }
    return {"pairing": pairing, "fluid": list(fluid), **rec}


def main() -> None:
    """Run both pairings and write the result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fluid", default="32x32")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--output", type=Path, default=HERE / "sliding_pairing_results.json")
    args = parser.parse_args()
    fluid = tuple(int(v) for v in args.fluid.split("x"))
    out = {"linear_shear": [], "crossing": []}
    for pairing in ("mortar", "nodal"):
        for cells in ((8, 8), (32, 32)):
            out["linear_shear"].append(linear_shear(pairing, cells))
        out["crossing"].append(crossing(pairing, fluid, args.steps))
    if MPI.COMM_WORLD.rank == 0:
        args.output.write_text(json.dumps(out, indent=1) + "\n")
        for r in out["linear_shear"]:
            for s in r["shifts"]:
                print(r["pairing"], r["cells"], {k: f"{v:.3g}" for k, v in s.items()})
        for r in out["crossing"]:
            print(r["pairing"], json.dumps(r["summary"]))


if __name__ == "__main__":
    main()
