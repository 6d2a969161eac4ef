# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The body-fitted reference of ``confined-cylinder``: steady Oldroyd-B flow past the cylinder.

``python -m fsi_dlm reference --problem confined-cylinder [--wi WI] [--h H]``
meshes the half channel around the cylinder
(:func:`fsi_dlm.reference.channel_meshes.confined_cylinder_mesh`),
solves DEVSS-G/SUPG Oldroyd-B flow by Newton's method with continuation in Wi
(:class:`fsi_dlm.reference.viscoelastic.SteadyOldroydB`) and writes the drag
factor ``K`` at each Wi reached to ``summary.json``.
"""

import logging
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.problems import confined_cylinder as problem
from fsi_dlm.problems import plain
from fsi_dlm.reference.channel_meshes import confined_cylinder_mesh
from fsi_dlm.reference.results import write_results
from fsi_dlm.reference.viscoelastic import OldroydB, SteadyOldroydB

__all__ = ["FIELDS", "H_DEFAULT", "KIND", "WI_STEP", "continuation_path", "fluid", "reference"]

logger = logging.getLogger(__name__)


KIND = "body-fitted reference (Oldroyd-B, steady: DEVSS-G/SUPG, Newton, continuation in Wi)"


#: Continuation step in Wi of the reference (halved where Newton fails).
WI_STEP = 0.1


#: Default mesh size at the cylinder of the reference, in radii.
H_DEFAULT = 0.04


def fluid(p):
    """The :class:`fsi_dlm.reference.viscoelastic.OldroydB` fluid of the values ``p``."""
    return OldroydB(
        eta_s=p.beta * p.eta,
        eta_p=(1.0 - p.beta) * p.eta,
        U=p.velocity,
        H=2.0 * p.radius,
        R=p.radius,
    )


def continuation_path(wi: float) -> list[float]:
    """``0, 0.1, ..., wi``: the Weissenberg numbers the reference passes through."""
    n = math.ceil(wi / WI_STEP - 1e-9)
    return [round(WI_STEP * i, 12) for i in range(n)] + [wi]


#: The reference's field file: the last converged state (v, p, tau) on the half channel.
FIELDS = "fluid.xdmf"


#: The last this many Newton residual norms in the failure's log line.
HISTORY = 10


def _write_state(solver, outdir: Path, comm: MPI.Comm) -> None:
    """:data:`FIELDS` (and its ``.h5``) from the solver's state, written then renamed."""
    tmp = Path(
        comm.bcast(tempfile.mkdtemp(dir=outdir, prefix=".fields-") if comm.rank == 0 else None)
    )
    try:
        solver.write_fields(tmp / FIELDS)
        comm.Barrier()
        if comm.rank == 0:
            for name in (FIELDS, Path(FIELDS).with_suffix(".h5").name):
                os.replace(tmp / name, outdir / name)
    finally:
        comm.Barrier()
        if comm.rank == 0:
            shutil.rmtree(tmp, ignore_errors=True)


def reference(p, h: float | None, outdir: Path, comm: MPI.Comm = MPI.COMM_WORLD) -> int:
    """The body-fitted Oldroyd-B reference: ``summary.json`` with ``drag_K`` (collective).

    Args:
        p: The problem's values (:class:`fsi_dlm.problems.parameters.Parameters`).
        h: Mesh size at the cylinder (default ``H_DEFAULT * radius``).
        outdir: Results folder.
        comm: Communicator.

    Returns:
        The exit code: 0, or 3 where Newton failed before ``wi`` (what was
        reached is in ``summary.json``, with the failed attempts' SNES residual
        norms; :data:`FIELDS` holds the last converged state).
    """
    R = p.radius
    h = H_DEFAULT * R if h is None else h
    if h > R:
        raise ConfigError(f"h = {h!r}: must be at most the radius {R!r}")
    t0 = time.perf_counter()
    msh, facets = confined_cylinder_mesh(
        comm, h, R=R, L_in=p.inlet_length * R, L_out=p.outlet_length * R
    )
    t_mesh = time.perf_counter() - t0
    solver = SteadyOldroydB(msh, facets, fluid(p))
    logger.info(
        "confined cylinder, body-fitted Oldroyd-B: Wi = %g, beta = %g, h = %g, %d cells, "
        "%d unknowns, %d process(es)",
        p.wi,
        p.beta,
        h,
        msh.topology.index_map(2).size_global,
        solver.W.dofmap.index_map.size_global * solver.W.dofmap.index_map_bs,
        comm.size,
    )
    steps, failure = _continuation(solver, p.wi)
    W = solver.W
    converged = failure is None
    last = steps[-1] if steps else {"Wi": None, "K": None, "K_integral": None}
    extra = _summary_extra(p, solver, steps, failure)
    result = {
        "solids": [],
        "mesh": {
            "h": h,
            "h_far": min(10 * h, R),
            "h_wake": 2 * h,
            "cells": msh.topology.index_map(2).size_global,
            "half": True,
        },
        "dofs": W.dofmap.index_map.size_global * W.dofmap.index_map_bs,
        "timings": {
            "mesh_s": comm.allreduce(t_mesh, op=MPI.MAX),
            "total_s": comm.allreduce(time.perf_counter() - t0, op=MPI.MAX),
        },
    }
    write_results(
        outdir,
        result,
        comm,
        problem=problem.NAME,
        parameters=plain(problem, p.values),
        kind=KIND,
        extra=extra,
    )
    _write_state(solver, Path(outdir), comm)
    if not converged:
        if comm.rank == 0:
            _log_failure(solver, failure, last, Path(outdir))
        return 3
    logger.info(
        "K = %.6f at Wi = %g; results in %s", last["K"], p.wi, Path(outdir) / "summary.json"
    )
    return 0


def _continuation(solver, wi_end: float) -> tuple[list[dict], float | None]:
    """The continuation to ``wi_end`` (:func:`continuation_path`), the drag at each Wi reached.

    Returns:
        The steps reached (``Wi``, ``K``, ``K_integral``, ``newton_iterations``) and
        the Wi where Newton failed (None if it reached ``wi_end``).
    """
    steps, failure = [], None
    for wi in continuation_path(wi_end):
        try:
            solver.continuation([wi])
        except RuntimeError:
            failure = wi
            break
        K, K_integral = solver.drag_coefficient(half=True)
        steps.append(
            {
                "Wi": wi,
                "K": K,
                "K_integral": K_integral,
                "newton_iterations": solver.iterations[-1][1],
            }
        )
        logger.info("Wi = %g: K = %.6f (integral %.6f)", wi, K, K_integral)
    return steps, failure


def _summary_extra(p, solver, steps: list[dict], failure: float | None) -> dict:
    """The summary's own keys: the drag, the continuation, Newton's failures, the conformation."""
    converged = failure is None
    last = steps[-1] if steps else {"Wi": None, "K": None, "K_integral": None}
    return {
        "converged": converged,
        "Wi": last["Wi"],
        "beta": p.beta,
        "drag_K": last["K"] if converged else None,
        "drag_K_integral": last["K_integral"] if converged else None,
        "drag": "K = F_x / (eta U), twice the half channel's reaction (drag_K_integral: the "
        "boundary integral of sigma n)",
        "continuation": steps,
        "newton_failed_at": failure,
        # the SNES residual norms of the last solve: the failed attempt where Newton failed
        "residual_history": solver.residuals,
        "failed_attempts": solver.failures,
        "conformation": solver.monitor.as_dict(),
        "fields": FIELDS,
        "fields_Wi": solver.Wi,
    }


def _log_failure(solver, failure: float, last: dict, outdir: Path) -> None:
    """The error line of a continuation that stopped at ``failure`` (rank 0)."""
    tried = solver.failures[-1] if solver.failures else {"Wi": failure, "residuals": []}
    logger.error(
        "Newton did not converge at Wi = %g (continuation step below 1e-3; the last "
        "attempt, at Wi = %.6g, %s, residual norms %s); last converged Wi = %s; the "
        "fields of Wi = %s in %s; results so far in %s",
        failure,
        tried["Wi"],
        tried.get("reason", ""),
        ", ".join(f"{r:.3e}" for r in tried["residuals"][-HISTORY:]),
        last["Wi"],
        solver.Wi,
        outdir / FIELDS,
        outdir / "summary.json",
    )
