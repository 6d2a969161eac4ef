# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Cost of a physical-time step of the 16-particle sliding frame against one factorisation + solve.

``shear-frame --particles 16 --area-fraction 0.2 --seed 0 --E 3e3 --dt 0.02``
(docs/frames.md) at F(``--fluid``): the mean wall (and process) time of
a step (the coupling, the sliding pairing's new ``P`` and reduced fluid
blocks, Newton's iterates of the 16 neo-Hookean disks, the linear solves)
against the floor, one fresh MUMPS factorisation + solve of that step's
system (the median of three, after the run), as in ``benchmarks/particle.py``;
both also in process time (the slowest process), which the other sessions of
a shared machine disturb less than the wall time.

    .venv/bin/python benchmarks/suspension.py [--fluid 128x128] [--steps 10] \\
        [--sliding-pairing mortar] [--solver reuse] [--frozen-shift] [--green-cost]

Two diagnostics of the route "a shift-independent factorisation, the sliding
constraint by multipliers" (benchmarks/README.md): ``--frozen-shift`` holds
the sliding pairing at its shift at t = 0 (not the physics: the top is paired
with the wrong bottom points; the particles move as before), so that no step
refactorises for the shift: what is left is the particles' share, the best
case of any shift-independent factorisation. ``--green-cost`` times, after
the run, MUMPS' entries of the inverse of the last system (a fresh
factorisation, :func:`fsi_dlm.engine.schur._get_inverse_function`) on the velocity
dofs of the bottom row and of the highest unknown row (a stand-in for the top
and bottom dofs of a shift-independent system), which the multipliers' Schur
complement would need after every factorisation, and the same by batched
solves (128 unit columns at a time). Serial only.

Writes ``benchmarks/suspension_results.json`` (``--output`` to change; one
record per fluid mesh and pairing, replaced when run again). Runs with one
BLAS thread (``OPENBLAS_NUM_THREADS=1`` unless set), as ``benchmarks/run.py``
does.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import argparse
import json
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.timing import Timings

HERE = Path(__file__).resolve().parent


def run(
    fluid: str,
    steps: int,
    pairing: str,
    frozen: bool = False,
    green: bool = False,
    solver: str = "reuse",
) -> dict:
    """One case: the step times, the solver's counts and the floor (and the diagnostics)."""
    comm = MPI.COMM_WORLD
    cells = tuple(int(v) for v in fluid.split("x"))
    p = Parameters(
        problem="shear-frame",
        particles=16,
        area_fraction=0.2,
        seed=0,
        fluid=cells,
        E=3e3,
        dt=0.02,
        t_end=steps * 0.02,
        sliding_pairing=pairing,
        solver=solver,
    ).validate()
    timings = Timings()
    s = DLMSolver(p, comm, timings=timings)
    if frozen:  # the pairing stays at its shift at t = 0 (a diagnostic, not the physics)
        pf = s.fluid.periodic
        pf.shift_at = lambda t, at=pf.shift_at: at(0.0)
    marks, cpu = [], []
    t0, c0 = time.perf_counter(), time.process_time()

    def on_step(solver, step, tc):
        marks.append(time.perf_counter())
        cpu.append(time.process_time())

    result = s.run(on_step=on_step)
    step_s = np.diff([t0, *marks])
    cpu_s = np.diff([c0, *cpu])
    floors, floor_cpu = [], []
    for _ in range(3):
        c1 = time.process_time()
        floors.append(s.direct_solve_seconds())
        floor_cpu.append(comm.allreduce(time.process_time() - c1, op=MPI.MAX))
    fact, solve = sorted(floors, key=sum)[1]
    floor_process = float(np.median(floor_cpu))
    rec = {
        "fluid": fluid,
        "sliding_pairing": pairing,
        "solver": solver,
        "processes": comm.size,
        "unknowns": s.linear.layout.size[1],
        "steps": result.steps,
        "converged": result.converged,
        "mean_step_s": float(step_s.mean()),
        "mean_step_process_s": float(comm.allreduce(cpu_s.mean(), op=MPI.MAX)),
        "floor_factorisation_s": fact,
        "floor_solve_s": solve,
        "ratio_mean_step_to_floor": float(step_s.mean() / (fact + solve)),
        # the same in process time (less sensitive to the other sessions on a shared machine)
        "floor_process_s": floor_process,
        "ratio_process": float(comm.allreduce(cpu_s.mean(), op=MPI.MAX) / floor_process),
        # what a step costs besides its factorisations: the least any scheme that keeps the
        # rest of the step (coupling, pairing, tangents, Newton's solves) and never
        # refactorised could reach
        "mean_step_without_factorisation_s": float(
            step_s.mean() - timings.as_dict().get("factorisation", 0.0) / max(result.steps, 1)
        ),
        "factorisations": s.factorisations,
        "krylov_iterations": s.krylov_iterations,
        "newton_iterations": s.newton_iterations,
        "timings": timings.as_dict(),
        "load_average": os.getloadavg()[0],
    }
    if frozen:
        rec["frozen_shift"] = True
    if green:
        rec["green"] = green_cost(s)
    s.close()
    return rec


def green_cost(s: DLMSolver) -> dict:
    """Seconds for the entries of the inverse of the system on the bottom and top rows' dofs.

    The rows: the velocity unknowns on the bottom side and on the highest row of
    unknowns (the top side's nodes are slaves of the pairing here). A fresh
    factorisation of the last system; then MUMPS' entries of the inverse (all
    pairs of those dofs) and the same columns by batched dense solves.
    """
    from petsc4py import PETSc

    from fsi_dlm.engine import schur
    from fsi_dlm.engine.solver_options import fresh_lu

    if s.comm.size != 1:
        raise SystemExit("--green-cost: serial only")
    lin, pm = s.linear, s.fluid.periodic.pmap
    bs = s.V.dofmap.index_map_bs
    y = s.V.tabulate_dof_coordinates()[pm.master_dofs // bs, 1]
    tol = 1e-9 * max(np.ptp(y), 1.0)
    rows = np.flatnonzero((np.abs(y - y.min()) < tol) | (np.abs(y - y.max()) < tol))
    dofs = np.sort(lin.layout.flat_index(0, rows.astype(np.int64)))
    A = lin.assembled()
    ksp, fact = fresh_lu(A, s.comm, "fsi_dlm_green_")
    F = ksp.getPC().getFactorMatrix()
    n = A.getSize()[0]
    t0 = time.perf_counter()
    for j0 in range(0, dofs.size, 128):
        cols = dofs[j0 : j0 + 128]
        B = PETSc.Mat().createDense((n, cols.size), comm=PETSc.COMM_SELF)
        B.setUp()
        B.getDenseArray()[:] = 0.0
        B.getDenseArray()[cols, np.arange(cols.size)] = 1.0
        B.assemble()
        X = PETSc.Mat().createDense((n, cols.size), comm=PETSc.COMM_SELF)
        X.setUp()
        X.assemble()
        F.matSolve(B, X)
        B.destroy()
        X.destroy()
    solves = time.perf_counter() - t0
    fn = schur._get_inverse_function()
    entries = None
    if fn is not None:
        t0 = time.perf_counter()
        ok = schur.FluidSchur._entries_from(None, fn, F, dofs, dofs) is not None
        entries = time.perf_counter() - t0 if ok else None
    ksp.destroy()
    A.destroy()
    return {
        "dofs": int(dofs.size),
        "factorisation_s": fact,
        "inverse_entries_s": entries,
        "batched_solves_s": solves,
    }


def main() -> None:
    """Run and write (merge) the result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fluid", default="128x128")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--sliding-pairing", default="mortar", choices=("mortar", "nodal"))
    parser.add_argument("--solver", default="reuse", choices=("reuse", "blr", "lu"))
    parser.add_argument("--frozen-shift", action="store_true", help="diagnostic (see above)")
    parser.add_argument("--green-cost", action="store_true", help="diagnostic (see above)")
    parser.add_argument("--output", type=Path, default=HERE / "suspension_results.json")
    args = parser.parse_args()
    rec = run(
        args.fluid,
        args.steps,
        args.sliding_pairing,
        args.frozen_shift,
        args.green_cost,
        args.solver,
    )
    if MPI.COMM_WORLD.rank != 0:
        return
    old = json.loads(args.output.read_text()) if args.output.exists() else []

    def key(r: dict) -> tuple:
        return (
            r["fluid"],
            r["sliding_pairing"],
            r.get("solver", "reuse"),
            r.get("processes", 1),
            r.get("frozen_shift"),
        )

    old = [r for r in old if key(r) != key(rec)]
    args.output.write_text(json.dumps([*old, rec], indent=1) + "\n")
    print(json.dumps({k: v for k, v in rec.items() if k != "timings"}, indent=1))
    print(json.dumps(rec["timings"]))


if __name__ == "__main__":
    main()
