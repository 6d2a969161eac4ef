# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study suspension``: the viscosity of suspensions in the sliding frame.

The cases are ``shear-frame`` runs (:func:`fsi_dlm.simulation.case.run_case` folders
``DIR/cases/<id>/``, read back when their ``summary.json`` holds the same parameters,
continued from their checkpoint when interrupted, as in ``study particle``):

``dilute``  one stiff disk per frame (Ca = 1e-5) at the area fractions ``phi`` of
            :data:`SIZES`: ``eta_eff / eta - 1`` against the meshed disk's ``phi``,
            the least-squares slope through the origin (and the linear coefficient of
            a fit ``a phi + b phi^2``) against the 2D dilute limit 2 of rigid disks
            (the 2D Einstein coefficient; e.g. Brady, Int. J. Multiphase Flow 10, 1984);
``ca``      one elastic disk per frame at phi = 0.05, Ca = eta gamma / mu over a range:
            ``eta_eff`` (mean over the last shear time) and the steady deformation D,
            against the dilute theory :func:`dilute_intrinsic_viscosity`;
``multi``   N disks at phi = 0.2 (random positions, seed 0; Ca = 1e-3) with the
            repulsion: ``eta_eff(t)``, its mean after ``gamma t = 2``, the closest
            approach of two particles, snapshots of the positions;
``frame``   the frame size and the seeds: ``16 L^2`` disks of the ``multi`` radius in
            ``L x L`` frames on the same cells (``64 L`` a side), several seeds each
            (the unit frame's seed 0 is the ``multi`` case): each run's mean
            ``eta_eff`` after ``gamma t = 2``, and per frame the mean over the seeds
            with its standard error;
``mesh``    the ``multi`` case's first steps (the same random configuration) on finer
            and finer cells: ``eta_eff`` at ``t = 0.1`` against the mesh, also per unit
            meshed area fraction (the disks' polygons grow with the mesh).

``--quick`` runs tiny versions (coarse meshes, a few steps) for a test. Writes
``DIR/suspension.json`` (every number), ``suspension_*.csv`` and the figures
``suspension_*.png`` into ``--figures`` (default ``DIR``), with
``suspension_study.json`` (the same record) there when that is another folder.

The cases are planned in :mod:`fsi_dlm.studies.suspension_cases`, run with
:mod:`fsi_dlm.studies.runner`, analysed in :mod:`fsi_dlm.studies.suspension_analysis`
and drawn in :mod:`fsi_dlm.studies.suspension_figures`.
"""

import argparse
import json
import logging
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.io.files import atomic_write_bytes, csv_bytes
from fsi_dlm.studies.runner import Case, failed_status, run_or_load, run_study_command
from fsi_dlm.studies.suspension_analysis import analyse
from fsi_dlm.studies.suspension_cases import PARTS, plan
from fsi_dlm.studies.suspension_figures import draw

__all__ = ["TABLES", "main", "run_suspension_study"]

logger = logging.getLogger(__name__)

#: Columns of ``suspension_<part>.csv``, by part.
TABLES = {
    "dilute": ["phi_nominal", "phi", "eta_eff", "intrinsic", "N1"],
    "ca": ["Ca", "phi", "eta_eff", "eta_eff_dilute_theory", "eta_eff_range", "N1", "D", "t_end"],
    "mesh": [
        "fluid",
        "cells_per_radius",
        "phi_meshed",
        "t",
        "eta_eff",
        "eta_eff_minus_1_per_phi",
        "change_to_finest",
        "change_to_finest_per_phi",
    ],
    "frame": [
        "L",
        "N",
        "seed",
        "fluid",
        "phi_meshed",
        "t_reached",
        "eta_eff_mean",
        "eta_eff_std",
        "eta_eff_sem",
        "N1_mean",
        "closest_gap_cells",
    ],
}


def _write(
    record: dict[str, Any],
    cases: list[Case],
    summaries: dict[str, dict],
    outdir: Path,
    figures_dir: Path,
    draw_figures: bool,
) -> None:
    """``suspension.json`` in ``outdir``; tables, figures (and the record) in ``figures_dir``."""
    files = []
    for part, columns in TABLES.items():
        if part in record:
            name = figures_dir / f"suspension_{part}.csv"
            atomic_write_bytes(name, csv_bytes(record[part]["rows"], columns))
            files.append(str(name))
    if draw_figures:
        for name, data in draw(record, cases, summaries).items():
            atomic_write_bytes(figures_dir / name, data)
            files.append(str(figures_dir / name))
    if figures_dir.resolve() != outdir.resolve():
        files.append(str(figures_dir / "suspension_study.json"))
    record["files"] = files
    text = (json.dumps(record, indent=1) + "\n").encode()
    atomic_write_bytes(outdir / "suspension.json", text)
    if figures_dir.resolve() != outdir.resolve():  # the record next to the figures
        atomic_write_bytes(figures_dir / "suspension_study.json", text)


def run_suspension_study(
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    quick: bool = False,
    parts: list[str] | None = None,
    figures_dir: Path | None = None,
    draw_figures: bool = True,
) -> dict[str, Any]:
    """Run (or read back) the cases, then write the record, tables and figures.

    Returns:
        The record (``suspension.json``), the same on every rank.

    Note:
        Collective.
    """
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    cases = plan(quick, parts)
    t0 = time.perf_counter()
    if comm.rank == 0:
        for d in (outdir / "cases", figures_dir):
            d.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    summaries, rows = {}, []
    for k, case in enumerate(cases, start=1):
        if case.id in summaries:  # a case of two parts (the unit frame's seed 0)
            continue
        logger.info("study suspension: case %d of %d, %s", k, len(cases), case.id)
        summary, reused = run_or_load(case, outdir / "cases" / case.id, comm)
        summaries[case.id] = summary
        rows.append(
            {
                "id": case.id,
                "group": case.group,
                "status": "done" if summary["converged"] else "failed",
                "reason": summary.get("reason"),
                "steps": summary["steps"],
                "wall_s": float(summary["timings"].get("total_s", 0.0)),
                "reused": reused,
            }
        )
    record, error = None, None
    if comm.rank == 0:
        try:
            record = analyse(cases, summaries)
            record.update(cases=rows, quick=bool(quick), mpi_size=comm.size)
            record["wall_s"] = round(time.perf_counter() - t0, 2)
            _write(record, cases, summaries, outdir, figures_dir, draw_figures)
        except Exception as e:  # passed on, so that no rank waits forever
            logger.exception("study suspension: the analysis or the figures failed")
            error = f"{type(e).__name__}: {e}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study suspension: {error}")
    return comm.bcast(record, root=0)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study suspension``.

    Returns:
        0 when every case ran to its end, 3 when one failed, 128 + signal number when
        interrupted (rerun the same command to continue).
    """
    record = run_study_command(
        args, "suspension", PARTS, run_suspension_study, draw_figures=not args.no_figures
    )
    return record if isinstance(record, int) else failed_status(record, "suspension")
