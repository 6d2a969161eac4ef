# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Cost of a physical-time step of a free particle against one factorisation + solve.

A stiff neo-Hookean particle in the sheared 2 x 1 box (``shear-particle``) at
F(128x64), about 300 solid nodes; the points change fluid cells as the
particle turns. Measured: the mean wall time of a step (coupling, Newton's
iterates, each a Krylov solve preconditioned by an earlier factorisation,
refactorised by the solver's rule) against the floor, one fresh MUMPS
factorisation + solve of that step's system (the median of three, after the
run). With ``--orbit`` the ellipse runs a full Jeffery turn and the wall time
is reported too.

    .venv/bin/python benchmarks/particle.py [--fluid 128x64] [--steps 20] [--orbit]

Writes ``benchmarks/particle_results.json`` (``--output`` to change). Runs
with one BLAS thread (``OPENBLAS_NUM_THREADS=1`` unless set), as
``benchmarks/run.py`` does.
"""

import os

# one BLAS thread, as benchmarks/run.py gives its cases (before numpy loads OpenBLAS): on the
# shared 2-core machine two threads per process doubled the step (0.97 s against 0.44 s)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.timing import Timings

HERE = Path(__file__).resolve().parent


def run(fluid: str, steps: int, orbit: bool) -> dict:
    """One case: the step times, the solver's counts and the floor."""
    values = dict(problem="shear-particle", fluid=fluid, radius=0.15, dt=0.02)
    if orbit:
        values.update(shape="ellipse", aspect=2.0)
    p = Parameters(**values)
    period = 2 * np.pi * (2.0 + 0.5) if orbit else None  # Jeffery's unbounded period, r = 2
    p.t_end = (1.15 * period) if orbit else steps * p.dt
    p.validate()
    timings = Timings()
    s = DLMSolver(p, timings=timings)
    marks = []
    t0 = time.perf_counter()
    result = s.run(on_step=lambda solver, step, tc: marks.append(time.perf_counter()))
    wall = time.perf_counter() - t0
    step_s = np.diff([t0, *marks])
    floors = sorted((s.direct_solve_seconds() for _ in range(3)), key=sum)
    fact, solve = floors[1]
    return {
        "fluid": fluid,
        "solid_nodes": s.solids[0].multipliers.size,
        "steps": result.steps,
        "converged": result.converged,
        "wall_s": wall,
        "mean_step_s": float(step_s.mean()),
        "median_step_s": float(np.median(step_s)),
        "floor_factorisation_s": fact,
        "floor_solve_s": solve,
        "ratio_mean_step_to_floor": float(step_s.mean() / (fact + solve)),
        # the first step carries the set-up (the Schur path: the fluid's factorisation and
        # the columns of F^-1 at the particle's cells); the others are the steady cost
        "first_step_s": float(step_s[0]),
        "mean_later_step_s": float(step_s[1:].mean()) if step_s.size > 1 else None,
        "ratio_later_steps_to_floor": (
            float(step_s[1:].mean() / (fact + solve)) if step_s.size > 1 else None
        ),
        "schur": getattr(s, "schur", None) is not None,
        "green_columns": getattr(getattr(s, "schur", None), "green_columns", None),
        "schur_size": getattr(getattr(s, "schur", None), "schur_size", None),
        "factorisations": s.factorisations,
        "krylov_iterations": s.krylov_iterations,
        "newton_iterations": s.newton_iterations,
        "timings": timings.as_dict(),
        "orbit": orbit,
    }


def main() -> None:
    """Run and write the result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fluid", default="128x64")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--orbit", action="store_true", help="a full turn of an ellipse")
    parser.add_argument("--output", type=Path, default=HERE / "particle_results.json")
    args = parser.parse_args()
    rec = run(args.fluid, args.steps, args.orbit)
    args.output.write_text(json.dumps(rec, indent=1) + "\n")
    print(json.dumps({k: v for k, v in rec.items() if k != "timings"}, indent=1))


if __name__ == "__main__":
    main()
