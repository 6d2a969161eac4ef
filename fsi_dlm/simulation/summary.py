# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``summary.json`` record of a run: convergence, unknowns, timings, each solid's results.

:func:`make_summary` gathers what a finished (or failed) run reports: the
convergence history, the unknowns, the timings and linear-solver counts, each
solid's force and largest displacement (and side profile where its problem
names one), the channel-bar keys of the first solid (``top_left``,
``force_on_bar``, ``left_side``) and, for an Oldroyd-B fluid, the conformation
record (:func:`polymer_summary`).
"""

import resource
from typing import Any

from mpi4py import MPI

import dolfinx
from fsi_dlm import __version__
from fsi_dlm.diagnostics.profiles import force_on_solid, max_displacement, side_profile
from fsi_dlm.engine.result import Result
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.timing import Timings

__all__ = ["HISTORY", "make_summary", "peak_memory_mb", "polymer_summary"]


#: The last this many pass (step) changes t_c in ``summary.json``'s ``residual_history``.
HISTORY = 10


def peak_memory_mb(comm) -> float:
    """The largest resident set size of the run so far over the processes, in MB (Linux).

    Note:
        Collective.
    """
    return comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, op=MPI.MAX) / 1024.0


def make_summary(solver: DLMSolver, result: Result, timings: Timings) -> dict[str, Any]:
    """The ``summary.json`` record of a finished (or failed) run.

    Note:
        Collective.
    """
    p = solver.params
    solids = []
    for body in solver.solids:
        record = {
            "name": body.name,
            "dofs": body.dofs(),
            "multiplier_points": body.multipliers.size,
            "force": force_on_solid(body.lam),
            "max_displacement": max_displacement(body.u),
        }
        if body.spec.profile is not None:
            record["profile"] = side_profile(body.u, *body.spec.profile)
        solids.append(record)
    # the channel-bar keys (of the first solid): its side profile and the top of it
    profile = solids[0].get("profile", {}) if solids else {}
    along = "y" if profile and "y" in profile else "x"
    top = {k: profile[k][-1] for k in (along, "ux", "uy", "du")} if profile.get(along) else {}
    return {
        "converged": bool(result.converged),
        "reason": result.reason,
        "steps": int(result.steps),
        "tc": [float(t) for t in result.tc],
        # pseudo-time: [step, new dt] of each growth of the step (fsi_dlm.engine.loops)
        "dt_growth": [[int(s), float(d)] for s, d in getattr(solver, "dt_growth", [])],
        "parameters": p.to_dict(),
        "dofs": solver.dofs(),
        "mpi_size": solver.comm.size,
        "timings": timings.as_dict(),
        "linear_solver": {
            "strategy": p.solver,
            "factorisations": solver.factorisations,
            "krylov_iterations": solver.krylov_iterations,
            # iterations per solve is krylov_iterations / linear_solves
            "linear_solves": solver.linear_solves,
            # the preconditioner's set-up: the MUMPS factorisations, in seconds
            "setup_s": timings.as_dict().get("factorisation", 0.0),
            "peak_memory_mb": peak_memory_mb(solver.comm),
        },
        "top_left": top,
        "force_on_bar": solids[0]["force"] if solids else None,
        "left_side": profile,
        "solids": solids,
        "residual_history": [float(t) for t in result.tc[-HISTORY:]],
        "fields_step": getattr(solver, "fields_step", None),
        **polymer_summary(solver),
        "versions": {"fsi_dlm": __version__, "dolfinx": dolfinx.__version__},
    }


def polymer_summary(solver: DLMSolver) -> dict[str, Any]:
    """An Oldroyd-B run's records: ``conformation`` and ``polymer_change_history`` (else none).

    ``conformation``: the least eigenvalue of ``c = I + (lambda / eta_p) tau`` over the
    run, where and when, and the steps where it was not positive definite
    (:class:`fsi_dlm.physics.conformation.ConformationMonitor`); ``polymer_change_history``: the
    last :data:`HISTORY` relative changes of ``tau`` between updates.
    """
    poly = getattr(solver, "polymer", None)
    if poly is None:
        return {}
    return {
        "conformation": poly.record(),
        "polymer_change_history": [float(c) for c in poly.changes[-HISTORY:]],
    }
