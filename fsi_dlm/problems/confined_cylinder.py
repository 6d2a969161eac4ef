# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The Oldroyd-B confined-cylinder benchmark: a fixed cylinder midway in a channel.

A cylinder of radius ``R`` (``--radius``) at the origin, midway in the channel
``[-L_in, L_out] x [-2R, 2R]`` (half-width ``2R``: blockage 0.5; ``L_in`` and
``L_out`` are ``--inlet-length`` and ``--outlet-length`` radii), creeping flow,
the Poiseuille profile of mean velocity ``U`` (``--velocity``) at the inlet, no
slip on the walls and the cylinder. Oldroyd-B fluid of total viscosity ``eta``
(``--eta``), viscosity ratio ``beta = eta_s / eta`` (``--beta``, in (0, 1];
0.59 in the benchmark) and Weissenberg number ``Wi = lambda U / R`` (``--wi``,
at least 0). The drag factor is ``K = F_x / (eta U)``; at ``Wi = 0`` the flow
is Newtonian (Stokes) of viscosity ``eta``.

``python -m fsi_dlm reference --problem confined-cylinder [--wi W] [--beta B]
[--h H]`` solves it body-fitted (:func:`reference`): steady Oldroyd-B by
:class:`fsi_dlm.viscoelastic.SteadyOldroydB` (DEVSS-G/SUPG, P2-P1-P1-P1,
Newton, continuation in Wi by steps of 0.1) on the gmsh mesh of the upper half
(:func:`fsi_dlm.viscoelastic.confined_cylinder_mesh`, curved triangles, size
``H`` on the cylinder, default ``0.04 R``), and writes ``summary.json`` with
``drag_K``, ``drag_K_integral`` (the boundary integral of the stress, a check)
and ``continuation`` (K at every continuation step). Where Newton fails (step
below 1e-3), ``summary.json`` holds what was reached, ``converged`` is false
and the exit code is 3.

``python -m fsi_dlm run --problem confined-cylinder`` builds the DLM/FD setup
(:func:`build`): the full channel, the cylinder a stiff disk held fixed (every
multiplier node at rest), the fluid Oldroyd-B by default (``--fluid-model``; the
engine's staggered polymer stress, :mod:`fsi_dlm.polymer`). Its ``drag_K`` on
the default mesh (``--fluid 320x32``, h = R/8) is within 0.2 % (D sets) and
1.4 % (B sets) of the body-fitted K at Wi = 0, within 1.3 % and 2 % at Wi = 0.6
(docs/viscoelastic.md).
"""

import dataclasses
import logging
import math
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm import polymer
from fsi_dlm.config import SETS, ConfigError
from fsi_dlm.problem import (
    Boundary,
    Free,
    NoSlip,
    Param,
    Setup,
    Velocity,
    rectangle_fluid,
    side,
    solid,
    tag_boundaries,
)

NAME = "confined-cylinder"
DESCRIPTION = "Oldroyd-B benchmark: a fixed cylinder midway in a channel (blockage 0.5)"

KIND = "body-fitted reference (Oldroyd-B, steady: DEVSS-G/SUPG, Newton, continuation in Wi)"
#: Continuation step in Wi of the reference (halved where Newton fails).
WI_STEP = 0.1
#: Default mesh size at the cylinder of the reference, in radii.
H_DEFAULT = 0.04

PARAMETERS = [
    *polymer.parameters(model="oldroyd-b"),  # --fluid-model, --wi (L = R), --beta
    Param("eta", 1.0, "total viscosity eta_s + eta_p"),
    Param("velocity", 1.0, "mean inflow velocity U"),
    Param("radius", 1.0, "cylinder radius R (channel half-width 2R)"),
    Param("inlet_length", 20.0, "channel length upstream of the centre, in radii"),
    Param("outlet_length", 20.0, "channel length downstream of the centre, in radii"),
    Param("fluid", "320x32", "DLM/FD fluid mesh NXxNY of the whole channel", kind="mesh"),
    Param("solid_h", None, "DLM/FD cylinder mesh size (default 1.5 fluid cells, B sets 0.7)"),
    Param("E", 1.0e6, "DLM/FD: Young's modulus of the pinned cylinder (mu = E/3)"),
]

logger = logging.getLogger(__name__)


def viscoelastic_scales(p) -> tuple[float, float]:
    """``(U, L)`` of ``Wi = lambda U / L``: the mean inflow velocity and the radius."""
    return p.velocity, p.radius


def fluid(p):
    """The :class:`fsi_dlm.viscoelastic.OldroydB` fluid of the values ``p``."""
    from fsi_dlm.viscoelastic import OldroydB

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


def solid_h_default(set_: str) -> float:
    """The default cylinder mesh size in fluid cells: 1.5 for the D sets, 0.7 for the B sets.

    Measured (docs/viscoelastic.md, "DLM/FD drag"): with multipliers on the boundary only
    (B), points 1.5 fluid cells apart let the flow through the cylinder (K 13 % low);
    0.7 holds it. With multipliers at every node (D), 1.5 is within 0.4 % at h = R/10.
    """
    return 1.5 if SETS[set_][0] else 0.7


def build(p, comm) -> Setup:
    """The DLM/FD setup: the whole channel, the cylinder a stiff disk held fixed.

    The disk (mesh size ``solid_h``, default :func:`solid_h_default` fluid cells)
    is pinned on its upstream half-circle, and its pinned nodes carry
    multipliers too (:attr:`fsi_dlm.problem.Solid.pinned_multipliers`), so the
    fluid is held at rest at every multiplier point of the set, on the whole
    boundary included. Pinned on its whole boundary, the incompressible solid's
    pressure would be defined only up to a constant (a singular system); half is
    enough to hold a disk this stiff (``E = 1e6``: K changes by 6e-6 relative
    to ``E = 1e8``). The engine adds the polymer stress (:mod:`fsi_dlm.polymer`, staggered) for
    ``fluid_model = oldroyd-b``.
    """
    from fsi_dlm import shapes

    R, U = p.radius, p.velocity
    x0, x1, H = -p.inlet_length * R, p.outlet_length * R, 2.0 * R
    s = x1 - x0
    bottom, top = side(1, -H, s), side(1, H, s)

    def inflow(x):
        return np.vstack([1.5 * U * (1.0 - (x[1] / H) ** 2), np.zeros_like(x[1])])

    fluid_domain = rectangle_fluid(
        comm,
        ((x0, -H), (x1, H)),
        p.fluid,
        [
            Boundary("inlet", Velocity(inflow), side(0, x0, s)),
            Boundary("outlet", Free(), side(0, x1, s)),
            Boundary("wall", NoSlip(), lambda x: bottom(x) | top(x)),
        ],
        eta=p.eta,
    )
    (nx, ny) = p.fluid
    h_fluid = max((x1 - x0) / nx, 2 * H / ny)
    h = p.solid_h if p.solid_h is not None else solid_h_default(p.set) * h_fluid
    disk = shapes.Disk((0.0, 0.0), R, min(h, R), name="cylinder")
    cylinder = solid(comm, disk, p.E / 3.0, p.set)
    half = tag_boundaries(
        cylinder.mesh,
        [(1, lambda x: x[0] <= 1e-10 * R), (2, lambda x: np.ones(x.shape[1], dtype=bool))],
    )
    cylinder = dataclasses.replace(
        cylinder,
        facet_tags=half,
        parts={"upstream": 1, "downstream": 2},
        pinned="upstream",
        pinned_multipliers=True,  # the fluid is held at rest at the pinned nodes too
    )
    return Setup(fluid_domain, [cylinder])


def run_summary(p, s: dict) -> dict:
    """The DLM/FD run's ``drag_K``: the cylinder's force x over ``eta U`` (the whole channel)."""
    cylinder = next(r for r in s["solids"] if r["name"] == "cylinder")
    return {
        "drag_K": cylinder["force"][0] / (p.eta * p.velocity),
        "drag": "K = F_x / (eta U), F the cylinder's force (the sum of its multipliers)",
    }


#: The reference's field file: the last converged state (v, p, tau) on the half channel.
FIELDS = "fluid.xdmf"
#: The last this many Newton residual norms in the failure's log line.
HISTORY = 10


def _write_state(solver, outdir: Path, comm: MPI.Comm) -> None:
    """:data:`FIELDS` (and its ``.h5``) from the solver's state, written then renamed."""
    import os
    import shutil
    import tempfile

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
        p: The problem's values (:class:`fsi_dlm.config.Parameters`).
        h: Mesh size at the cylinder (default ``H_DEFAULT * radius``).
        outdir: Results folder.
        comm: Communicator.

    Returns:
        The exit code: 0, or 3 where Newton failed before ``wi`` (what was
        reached is in ``summary.json``, with the failed attempts' SNES residual
        norms; :data:`FIELDS` holds the last converged state).
    """
    from fsi_dlm import problems
    from fsi_dlm.bodyfitted_cli import write_results
    from fsi_dlm.viscoelastic import SteadyOldroydB, confined_cylinder_mesh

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
    steps, failure = [], None
    for wi in continuation_path(p.wi):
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
    W = solver.W
    converged = failure is None
    last = steps[-1] if steps else {"Wi": None, "K": None, "K_integral": None}
    extra = {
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
        problem=NAME,
        parameters=problems.plain(sys.modules[__name__], p.values),
        kind=KIND,
        extra=extra,
    )
    _write_state(solver, Path(outdir), comm)
    if not converged:
        if comm.rank == 0:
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
                Path(outdir) / FIELDS,
                Path(outdir) / "summary.json",
            )
        return 3
    logger.info(
        "K = %.6f at Wi = %g; results in %s", last["K"], p.wi, Path(outdir) / "summary.json"
    )
    return 0
