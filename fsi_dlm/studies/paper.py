# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The parameter studies of the paper's section 5 (Figs. 2-9): running them.

``python -m fsi_dlm study NAME --output DIR`` (:mod:`fsi_dlm.studies.command`)
runs every case of one study for the four sets of Table 1 through
:func:`run_study` and draws the paper's figures from them:

==============  ==========================================================  ===========
study           cases (each for B_V, D_V, D_SV, B_SV)                       figures
==============  ==========================================================  ===========
``mesh``        F(20x20)/S(2x10) ... F(60x60)/S(6x30), dp = 1, dt = 1e-3    2, 3, 4
``mesh-dp10``   the same at dp = 10                                         5
``dt``          dt = 0.1, 0.01, 0.001, 0.0001 at F(50x50)/S(5x25)           6
``ratio``       S(2x10) ... S(10x50), S(15x75), S(20x100) at F(50x50)       7, 8
``flow``        F(50x50)/S(5x25), fields written; shear rate, streamlines   9
==============  ==========================================================  ===========

Layout of ``DIR``:

- ``cases/<case-id>/``: one :func:`fsi_dlm.simulation.case.run_case` results folder per
  case (``summary.json``, ``config.toml``, ``checkpoint.npz``, fields for
  ``flow``). A case whose ``summary.json`` exists is read back, not
  recomputed; a case stopped by SIGINT/SIGTERM continues from its
  checkpoint. Rerunning the same command after Ctrl-C therefore goes on
  where it stopped.
- ``<study>_*.png``: the figures, four panels (a) B_V, (b) D_V, (c) D_SV,
  (d) B_SV as in the paper (or ``--figures DIR2``).
- ``<study>_cases.csv``: one row per case (status, steps, top-left ``|u|``,
  error against the body-fitted reference, wall time);
  ``<study>_profiles.csv``: the plotted left-side profiles;
  ``<study>.json``: all of it, with the derived conclusions (spread between
  sets, dt spread, refused cases, shear-rate jump).

Solids whose collocation points the fluid velocity cannot carry are refused
by the solver before factorising (:class:`fsi_dlm.fem.coupling.CollocationError`);
the study records them as ``collocation too dense`` and says so in the
figure legends.

The parts, a module each: the studies and their cases
(:mod:`~fsi_dlm.studies.paper_cases`), the shear-rate jump of ``flow``
measured on the converged state (:mod:`~fsi_dlm.studies.paper_flow`), the
record and its conclusions (:mod:`~fsi_dlm.studies.paper_record`), the
tables (:mod:`~fsi_dlm.studies.paper_tables`) and the figures
(:mod:`~fsi_dlm.studies.paper_figures`).

Every rank runs every case (collectively); rank 0 alone draws and writes
the tables, atomically.
"""

import json
import logging
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import atomic_write_bytes, read_json
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import run_case
from fsi_dlm.studies.paper_cases import Case, Study, get_study, study_cases
from fsi_dlm.studies.paper_flow import flow_samples
from fsi_dlm.studies.paper_record import study_record
from fsi_dlm.studies.paper_tables import write_outputs

__all__ = ["run_study"]

logger = logging.getLogger(__name__)


class _StepTag(logging.Filter):
    """Prefix the solver's per-step log lines with the case number."""

    def __init__(self, tag: str):
        super().__init__()
        self.tag = tag

    def filter(self, record: logging.LogRecord) -> bool:
        record.msg = f"[{self.tag}] {record.msg}"
        return True


def _idle_barrier(comm: MPI.Comm, poll: float = 0.01) -> None:
    """A barrier that sleeps while it waits (a busy wait slows rank 0 on few cores)."""
    req = comm.Ibarrier()
    while not req.Test():
        time.sleep(poll)


def _exists(paths: list[Path], comm: MPI.Comm) -> bool:
    ok = all(p.exists() for p in paths) if comm.rank == 0 else None
    return bool(comm.bcast(ok, root=0))


def _fields_present(folder: Path) -> list[Path]:
    return [folder / n for n in ("fluid.h5", "solid_deformed.h5", checkpoint.FILENAME)]


def _guess_cost(p: Parameters) -> float:
    """Rough relative cost: fluid cells times expected steps (for the time-left estimate)."""
    steps = 4.0 if p.steady else 3.0 + 0.02 / p.dt
    return p.fluid[0] * p.fluid[1] * steps


def _run_or_load(
    case: Case,
    folder: Path,
    comm: MPI.Comm,
    petsc_options: dict[str, str] | None,
    checkpoint_every: int,
) -> tuple[dict[str, Any], bool]:
    """The summary of a case: read back if complete, else run (or resumed) now.

    Returns:
        ``(summary, reused)``.

    Raises:
        ConfigError: If the folder holds another case's results.
        Interrupted: On SIGINT/SIGTERM, after the case's checkpoint is written.
    """
    summary = read_json(folder / "summary.json", comm)
    expected = case.params.to_dict()
    if summary is not None:
        if not _same_parameters(summary.get("parameters") or {}, expected):
            raise ConfigError(
                f"{folder}: holds a case with other parameters than {case.id}; "
                "remove the folder or use another --output"
            )
        needs = _fields_present(folder) if case.write_fields and summary["converged"] else []
        if _exists(needs, comm):
            return summary, True
    resume = summary is None and _exists([folder / checkpoint.FILENAME], comm)
    if resume:
        resume = _same_parameters(_config_of(folder, comm) or {}, expected)
        if resume and comm.rank == 0:
            logger.info("continuing %s from its checkpoint", case.id)
    summary = run_case(
        case.params,
        folder,
        comm,
        petsc_options=petsc_options,
        checkpoint_every=checkpoint_every,
        write_fields=case.write_fields,
        resume=resume,
    )
    return summary, False


def _same_parameters(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Parameter dictionaries equal, a key missing in one counting as its default.

    So a results folder written before a new (defaulted) parameter existed
    still matches.
    """
    if not a or not b:
        return False
    defaults = Parameters().to_dict()
    keys = set(a) | set(b)
    return all(a.get(k, defaults.get(k)) == b.get(k, defaults.get(k)) for k in keys)


def _config_of(folder: Path, comm: MPI.Comm) -> dict[str, Any] | None:
    """The parameters of ``folder/config.toml`` (rank 0 reads), or None."""
    import tomllib

    data = None
    if comm.rank == 0:
        try:
            data = Parameters.from_dict(
                tomllib.loads((folder / "config.toml").read_text())
            ).to_dict()
        except (OSError, ValueError, ConfigError):
            data = None
    return comm.bcast(data, root=0)


def _fmt_s(s: float) -> str:
    s = max(0.0, s)
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def _time_left(remaining: list[Case], cases: list[Case], walls: dict[str, float]) -> float | None:
    """Seconds left: a finished case of the same config if any, else cost-scaled mean."""
    if not walls:
        return None
    done = [c for c in cases if c.id in walls]
    rate = sum(walls[c.id] for c in done) / max(sum(_guess_cost(c.params) for c in done), 1e-30)
    total = 0.0
    for c in remaining:
        same = [walls[d.id] for d in done if d.group == c.group]
        total += same[-1] if same else rate * _guess_cost(c.params)
    return total


def _flow_samples_cached(
    case: Case, folder: Path, summary: dict[str, Any], comm: MPI.Comm
) -> dict[str, Any]:
    """The ``flow`` case's samples: read back from ``flow_samples.json``, else measured now."""
    path = folder / "flow_samples.json"
    data = read_json(path, comm)
    if data is None or not _exists([folder / "flow_zoom.npz"], comm):
        data = flow_samples(case.params, folder, summary["left_side"], comm)
        if comm.rank == 0:
            atomic_write_bytes(path, (json.dumps(data) + "\n").encode())
        comm.Barrier()
    return data


def _run_one(
    name: str,
    k: int,
    cases: list[Case],
    outdir: Path,
    comm: MPI.Comm,
    walls: dict[str, float],
    t0: float,
    petsc_options: dict[str, str] | None,
    checkpoint_every: int,
) -> tuple[Case, dict[str, Any], bool, dict[str, Any]]:
    """Case ``k`` (from 1) of study ``name``, run or read back and logged.

    Its wall time goes into ``walls`` (for the time-left estimate of the next).

    Returns:
        ``(case, summary, reused, extra)``, ``extra`` the ``flow`` study's
        shear-rate jump and leakage.

    Note:
        Collective.
    """
    n = len(cases)
    case = cases[k - 1]
    folder = outdir / "cases" / case.id
    if comm.rank == 0:
        left = _time_left(cases[k - 1 :], cases, walls)
        logger.info(
            "study %s: case %d of %d, %s (set %s, %s): elapsed %s%s",
            name,
            k,
            n,
            case.id,
            case.params.set,
            case.label,
            _fmt_s(time.perf_counter() - t0),
            f", about {_fmt_s(left)} left" if left is not None else "",
        )
    solver_logger = logging.getLogger("fsi_dlm.engine.solver")
    tag = _StepTag(f"{name} {k}/{n}")
    solver_logger.addFilter(tag)
    try:
        summary, reused = _run_or_load(case, folder, comm, petsc_options, checkpoint_every)
    finally:
        solver_logger.removeFilter(tag)
    if not reused and comm.rank == 0:  # samples of an earlier run of this case are stale
        for stale in ("flow_samples.json", "flow_zoom.npz"):
            (folder / stale).unlink(missing_ok=True)
    comm.Barrier()
    wall = float(comm.bcast(summary["timings"].get("total_s", 0.0), root=0))
    walls[case.id] = wall
    extra = {}
    if name == "flow" and summary["converged"]:
        samples = _flow_samples_cached(case, folder, summary, comm)
        extra = {"shear_jump": samples["lines"], "leak": samples["leak"]}
    if comm.rank == 0:
        top = summary.get("top_left", {})
        logger.info(
            "study %s: case %d of %d %s: %s%s, %d %s, top-left |u| = %s, %.1f s",
            name,
            k,
            n,
            "read back" if reused else "done",
            "converged" if summary["converged"] else "not solved",
            "" if summary["converged"] else f": {summary['reason'][:110]}...",
            summary["steps"],
            "passes" if case.params.steady else "steps",
            f"{top['du']:.5e}" if "du" in top else "-",
            wall,
        )
    return case, summary, reused, extra


def _finish(
    study: Study,
    cases: list[Case],
    results: list[tuple[Case, dict[str, Any], bool, dict[str, Any]]],
    steady: bool,
    comm: MPI.Comm,
    t0: float,
    walls: dict[str, float],
    outdir: Path,
    figures_dir: Path,
    draw: bool,
) -> dict[str, Any]:
    """The study's record, with its tables and figures written (rank 0 only)."""
    record = study_record(study, cases, results, steady, comm.size)
    record["wall_s"] = {
        "this_run": round(time.perf_counter() - t0, 3),
        "cases_sum": round(sum(walls.values()), 3),
    }
    record["files"] = write_outputs(record, outdir, figures_dir, draw)
    logger.info(
        "study %s finished in %s (cases' own wall time %s); figures and tables in %s",
        study.name,
        _fmt_s(record["wall_s"]["this_run"]),
        _fmt_s(record["wall_s"]["cases_sum"]),
        figures_dir,
    )
    return record


def run_study(
    name: str,
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    sets: list[str] | None = None,
    steady: bool = False,
    configs: list[dict[str, Any]] | None = None,
    figures_dir: Path | None = None,
    petsc_options: dict[str, str] | None = None,
    checkpoint_every: int = 10,
    draw: bool = True,
) -> dict[str, Any]:
    """Run (or read back) every case of a study, then write its tables and figures.

    Args:
        name: A key of :data:`STUDIES`.
        outdir: Study folder; cases go to ``outdir/cases/<case-id>/``.
        comm: Communicator; every rank runs every case.
        sets: Sets to run (default all four).
        steady: Steady mode for every case (refused for ``dt``).
        configs: Replace the study's configs (see :func:`study_cases`).
        figures_dir: Where the PNGs and tables go (default ``outdir``).
        petsc_options: Extra solver options for :func:`fsi_dlm.simulation.case.run_case`.
        checkpoint_every: Checkpoint every N pseudo-time steps.
        draw: Draw the PNGs (tables are always written).

    Returns:
        The study record (also ``<study>.json``), the same on every rank.

    Raises:
        ConfigError: On bad input.
        Interrupted: On SIGINT/SIGTERM; rerun to continue.

    Note:
        Collective.
    """
    study = get_study(name)
    cases = study_cases(name, sets, steady, configs)
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    if comm.rank == 0:
        (outdir / "cases").mkdir(parents=True, exist_ok=True)
        figures_dir.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    t0 = time.perf_counter()
    walls: dict[str, float] = {}
    results = []
    for k in range(1, len(cases) + 1):
        results.append(
            _run_one(name, k, cases, outdir, comm, walls, t0, petsc_options, checkpoint_every)
        )
    record = None
    error = None
    if comm.rank == 0:
        try:
            record = _finish(
                study, cases, results, steady, comm, t0, walls, outdir, figures_dir, draw
            )
        except Exception as e:  # passed to every rank, so that none waits forever
            logger.exception("study %s: writing the tables or figures failed", name)
            error = f"{type(e).__name__}: {e}"
    _idle_barrier(comm)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study {name}: {error}")
    return comm.bcast(record, root=0)
