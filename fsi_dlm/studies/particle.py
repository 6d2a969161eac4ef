# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study particle``: a free particle in shear and in elongation.

The cases (each a :func:`fsi_dlm.simulation.case.run_case` folder ``DIR/cases/<id>/``, read back
when its ``summary.json`` holds the same parameters, continued from its checkpoint
when it was interrupted) and the body-fitted references (``python -m fsi_dlm
reference --problem ...`` through :func:`fsi_dlm.reference.command.run`,
``DIR/references/<id>/``):

- ``disk``: stiff disk (Ca = 1e-3, radius 0.1, box 2x1) at three fluid meshes: mean
  ``omega`` over a window against the body-fitted torque-free rate, rate;
- ``disk-dt``: the same disk at smaller dt over a shorter time: the order in dt of its rate
  and the rate extrapolated to dt = 0 at each mesh;
- ``ellipse``: stiff ellipse (aspect 2, semi-major 0.15) over a full turn: period against
  the body-fitted orbit and Jeffery (1922), centroid drift;
- ``dt``: the ellipse's angle at a fixed time for several dt: order in time;
- ``dt-soft``: a soft disk's deformation D early in its transient (t ~ its relaxation time)
  for dt halved four times: the order in dt of a quantity that the time error dominates
  (backward Euler: first order);
- ``soft``: soft disks, Ca = 0.025 ... 0.2 in the box 2x1: steady D / Ca and angle;
- ``soft-box``: Ca = 0.025 in the box 4x2 at the same cell size (the small-Ca limit);
- ``aspect``: stiff ellipses of other aspect ratios (1.5, 3, 4) over a quarter turn with the
  problem's defaults (dt, solid mesh size): period against the body-fitted orbit (the
  defaults must hold without tuning per case);
- ``elongation``: a disk in planar elongation (Ca_e = 0.01), boxes 1, 2, 4: D against the
  body-fitted linearised deformation, D / (2 Ca_e) -> 1.

``--quick`` runs tiny versions (coarse meshes, short times; no full turn) in well under
a minute; ``--parts`` selects some of the groups above. Writes ``DIR/particle.json``
(every number), ``particle_*.csv`` and the figures ``particle_*.png``
(:mod:`fsi_dlm.studies.particle_figures`) into ``--figures`` (default ``DIR``), with
``particle_study.json`` (the same record) there when that is another folder.

The cases are planned in :mod:`fsi_dlm.studies.particle_cases`, run with
:mod:`fsi_dlm.studies.runner` and analysed in :mod:`fsi_dlm.studies.particle_analysis`.
"""

import argparse
import json
import logging
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.io.files import atomic_write_bytes, csv_bytes
from fsi_dlm.studies.particle_cases import PARTS, plan
from fsi_dlm.studies.runner import (
    Case,
    body_fitted_reference,
    failed_status,
    run_or_load,
    run_study_command,
)

__all__ = ["TABLES", "main", "run_particle_study"]

logger = logging.getLogger(__name__)

#: ``particle_<part>.csv``: the record's part, its list of rows and their columns.
TABLES = {
    "disk": (
        "rows",
        [
            "fluid",
            "h",
            "omega",
            "omega_std",
            "error",
            "rel_error",
            "rate",
            "area_change",
            "centroid_drift",
        ],
    ),
    "dt": ("rows", ["dt", "theta", "difference", "order", "minus_smallest"]),
    "dt_soft": (
        "rows",
        [
            "dt",
            "D",
            "D_over_Ca",
            "D_difference",
            "D_order",
            "D_error",
            "theta",
            "theta_difference",
            "theta_order",
            "theta_error",
        ],
    ),
    "soft": (
        "rows",
        [
            "Ca",
            "box",
            "fluid",
            "h",
            "D_over_Ca",
            "D_over_Ca_min",
            "D_over_Ca_max",
            "D_over_Ca_last",
            "theta_deg",
            "theta_deg_min",
            "theta_deg_max",
            "theta_deg_last",
            "omega",
            "D_over_Ca_theory",
            "theta_theory",
            "omega_theory",
            "area_change",
            "centroid_drift",
        ],
    ),
    "aspect": (
        "rows",
        [
            "aspect",
            "fluid",
            "t_quarter_turn",
            "period",
            "reference_period",
            "jeffery_period",
            "rel_error_reference",
            "area_change",
            "centroid_drift",
        ],
    ),
    "elongation": (
        "rows",
        [
            "box",
            "fluid",
            "h",
            "Ca_e",
            "t",
            "D",
            "D_reference",
            "D_over_2Ca",
            "D_over_2Ca_reference",
            "rel_diff",
            "area_change",
        ],
    ),
}


def _run_cases(
    cases: list[Case], outdir: Path, comm: MPI.Comm, t0: float
) -> tuple[dict[str, dict], list[dict[str, Any]]]:
    """Run (or read back) every case, logged: the summaries by id and a row per case.

    Note:
        Collective.
    """
    summaries, rows = {}, []
    for k, case in enumerate(cases, start=1):
        logger.info(
            "study particle: case %d of %d, %s: elapsed %.0f s",
            k,
            len(cases),
            case.id,
            time.perf_counter() - t0,
        )
        summary, reused = run_or_load(case, outdir / "cases" / case.id, comm)
        summaries[case.id] = summary
        wall = float(summary["timings"].get("total_s", 0.0))
        rows.append(
            {
                "id": case.id,
                "group": case.group,
                "status": "done" if summary["converged"] else "failed",
                "reason": summary.get("reason"),
                "steps": summary["steps"],
                "wall_s": wall,
                "reused": reused,
            }
        )
        logger.info(
            "study particle: %s %s: %s, %d steps, %.1f s",
            case.id,
            "read back" if reused else "done",
            rows[-1]["status"],
            summary["steps"],
            wall,
        )
    return summaries, rows


def run_particle_study(
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    quick: bool = False,
    parts: list[str] | None = None,
    figures_dir: Path | None = None,
    draw: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run (or read back) the cases and references, then write the record, tables, figures.

    Args:
        outdir: Study folder (``cases/``, ``references/``, ``particle.json``).
        comm: Communicator; every rank runs every case.
        quick: The tiny version (see :data:`fsi_dlm.studies.particle_cases.SIZES`).
        parts: Groups of :data:`fsi_dlm.studies.particle_cases.PARTS` to run (default all).
        figures_dir: Where the PNGs, CSVs and a copy of the record go (default ``outdir``).
        draw: Draw the figures.
        quiet: Log warnings only.

    Returns:
        The record (``particle.json``), the same on every rank.

    Raises:
        ConfigError: On a folder holding other parameters.
        Interrupted: On SIGINT/SIGTERM (rerun to continue).

    Note:
        Collective.
    """
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    cases, refs = plan(quick, parts)
    t0 = time.perf_counter()
    if comm.rank == 0:
        for d in (outdir / "cases", outdir / "references", figures_dir):
            d.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    references = {}
    for name, argv in refs.items():
        references[name] = body_fitted_reference(
            name, argv, outdir / "references" / name, comm, quiet
        )
    summaries, rows = _run_cases(cases, outdir, comm, t0)
    record, error = None, None
    if comm.rank == 0:
        try:
            from fsi_dlm.studies.particle_analysis import analyse

            record = analyse(cases, summaries, references, quick)
            record.update(mpi_size=comm.size, cases=rows, references_args=refs)
            record["wall_s"] = {
                "this_run": round(time.perf_counter() - t0, 2),
                "cases_sum": round(sum(r["wall_s"] for r in rows), 2),
                "references_sum": round(
                    sum(r.get("timings", {}).get("total_s", 0.0) for r in references.values()), 2
                ),
            }
            record["files"] = _write(record, cases, outdir, figures_dir, draw)
        except Exception as e:  # passed on, so that no rank waits forever
            logger.exception("study particle: the analysis or the figures failed")
            error = f"{type(e).__name__}: {e}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study particle: {error}")
    record = comm.bcast(record, root=0)
    logger.info(
        "study particle finished in %.0f s; results in %s", record["wall_s"]["this_run"], outdir
    )
    return record


def _write(record: dict, cases: list[Case], outdir: Path, figures_dir: Path, draw: bool) -> list:
    """``particle.json`` in ``outdir``; tables, figures (and the record) in ``figures_dir``."""
    files = []

    def put(name: str, data: bytes, where: Path = figures_dir) -> None:
        atomic_write_bytes(where / name, data)
        files.append(str(where / name))

    for part, (key, columns) in TABLES.items():
        if part in record:
            put(f"particle_{part}.csv", csv_bytes(record[part][key], columns))
    if "ellipse" in record:
        e = record["ellipse"]
        keys = [
            "period",
            "period_from_half_turn",
            "reference_period",
            "jeffery_period",
            "rel_error_reference",
            "rel_error_jeffery",
            "centroid_drift",
            "area_change",
        ]
        put(
            "particle_ellipse.csv",
            csv_bytes([{"quantity": k, "value": e[k]} for k in keys], ["quantity", "value"]),
        )
    put(
        "particle_cases.csv",
        csv_bytes(
            record["cases"], ["id", "group", "status", "steps", "wall_s", "reused", "reason"]
        ),
    )
    if draw:
        from fsi_dlm.studies import particle_figures as figs

        for name, data in figs.draw_all(record, cases, outdir).items():
            put(name, data)
    record["files"] = files + [str(outdir / "particle.json")]
    text = (json.dumps(record, indent=1) + "\n").encode()
    if figures_dir.resolve() != outdir.resolve():
        put("particle_study.json", text)
        record["files"] = files + [str(outdir / "particle.json")]
        text = (json.dumps(record, indent=1) + "\n").encode()
    atomic_write_bytes(outdir / "particle.json", text)
    return record["files"]


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study particle``.

    Returns:
        0 when every case ran to its end, 3 when one failed, 128 + signal number when
        interrupted (rerun the same command to continue).
    """
    record = run_study_command(
        args,
        "particle",
        PARTS,
        run_particle_study,
        before=plan,
        draw=not args.no_figures,
        quiet=args.quiet,
    )
    return record if isinstance(record, int) else failed_status(record, "particle")
