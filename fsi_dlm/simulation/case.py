# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""One case, from validated parameters to a results folder: ``run_case``.

:func:`run_case` builds the solver, writes ``config.toml``, runs the engine with
its checkpoints (and an optional time series of the fields), and at the end
writes the field files and the picture (:mod:`fsi_dlm.io.fields`,
:mod:`fsi_dlm.io.picture`) and ``summary.json``
(:func:`fsi_dlm.simulation.summary.make_summary`). SIGINT and SIGTERM stop it
after a checkpoint (:class:`Interrupted`); ``resume=True`` continues from one.
The command line in front of it is :mod:`fsi_dlm.simulation.command`.
"""

import logging
import signal
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from fsi_dlm import __version__
from fsi_dlm.diagnostics import particles
from fsi_dlm.diagnostics.bulk import BulkStress
from fsi_dlm.engine.result import Result, SolverError
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.errors import ConfigError
from fsi_dlm.fem.coupling import CollocationError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_bytes,
    to_toml,
)
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.summary import make_summary
from fsi_dlm.timing import Timings

__all__ = [
    "Interrupted",
    "check_shifts",
    "make_folder",
    "periodic_shifts",
    "run_case",
    "setup_logging",
]

logger = logging.getLogger("fsi_dlm")


class Interrupted(Exception):  # noqa: N818
    """SIGINT or SIGTERM arrived; a checkpoint has been written."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def setup_logging(quiet: bool = False, verbose: bool = False, comm: MPI.Comm = MPI.COMM_WORLD):
    """Log to stderr on rank 0 only (warnings and errors from the other ranks)."""
    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    if comm.rank != 0:
        level = logging.ERROR
    logging.basicConfig(
        level=level, format="%(asctime)s fsi_dlm: %(message)s", datefmt="%H:%M:%S", force=True
    )
    for noisy in ("matplotlib", "PIL", "h5py"):  # their debug messages are not ours
        logging.getLogger(noisy).setLevel(max(level, logging.INFO))


class _Signals:
    """Turn SIGINT/SIGTERM into a flag that the loop checks collectively after each step."""

    def __init__(self) -> None:
        self.received = 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "_Signals":
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.received = signum

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def run_case(
    params: Parameters,
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    petsc_options: dict[str, str] | None = None,
    checkpoint_every: int = 10,
    save_every: int = 0,
    write_fields: bool = True,
    resume: bool = False,
) -> dict[str, Any]:
    """Run one case into ``outdir`` and return its summary (also in ``summary.json``).

    Args:
        params: Validated parameters.
        outdir: Results folder (created).
        comm: Communicator.
        petsc_options: Extra solver options (without the ``fsi_dlm_`` prefix).
        checkpoint_every: Checkpoint every N steps (0: only at the end).
        save_every: Time series of the fields (XDMF and VTK) every N steps (0: off).
        write_fields: Write the field files and the PNG at the end.
        resume: Continue from ``outdir/checkpoint.npz``.

    Raises:
        Interrupted: After writing a checkpoint, on SIGINT/SIGTERM.

    Note:
        Collective.
    """
    outdir = Path(outdir)
    timings = Timings()
    if resume and params.t_end is not None and params.fluid_model == "oldroyd-b":
        raise ConfigError(  # the checkpoint holds the solids, not the polymer's stress history
            f"resume = {str(outdir)!r}: an Oldroyd-B run in physical time cannot be resumed "
            "(the checkpoint does not hold the polymer stress); rerun it from t = 0"
        )
    # set up first: bad input (a solid outside the domain, a bad mesh file) writes nothing
    solver = DLMSolver(params, comm, timings=timings, petsc_options=petsc_options)
    logger.info(
        "fsi_dlm %s, %d process(es): %s",
        __version__,
        comm.size,
        ", ".join(f"{k}={v}" for k, v in params.to_dict().items()),
    )
    make_folder(outdir, comm)
    atomic_write_text(
        outdir / "config.toml",
        to_toml(params.to_toml_dict(), f"fsi_dlm {__version__}: resolved parameters"),
        comm,
    )
    state = _resumed_state(solver, outdir, comm) if resume else None
    trackers = None
    if any(b.spec.pinned is None for b in solver.solids):
        trackers = particles.SolidTrackers(solver, state.get("particles") if state else None)
    frame = solver.fluid.periodic is not None and solver.fluid.periodic.shear_rate
    bulk_record = BulkStress(solver, state.get("bulk") if state else None) if frame else None
    series = None
    if write_fields and save_every:
        from fsi_dlm.io.series import FieldSeries

        series = FieldSeries(solver, outdir, save_every)

    def save_checkpoint(step: int, tcs: list[float]) -> None:
        with timings.phase("checkpoint"):
            checkpoint.save(
                outdir / checkpoint.FILENAME,
                [b.u for b in solver.solids],
                [b.ps for b in solver.solids],
                _checkpoint_record(solver, params, step, tcs, trackers, bulk_record),
                comm,
            )

    tcs_seen: list[float] = list(state["tc"]) if state else []
    with _Signals() as sig:

        def on_step(s: DLMSolver, step: int, tc: float) -> None:
            tcs_seen.append(tc)
            if trackers is not None:
                trackers.record(s)
            if bulk_record is not None:
                bulk_record.record(s)
            if series is not None and step % save_every == 0:
                with timings.phase("output"):
                    series.write(step)
            if checkpoint_every and step % checkpoint_every == 0:
                save_checkpoint(step, tcs_seen)
            if comm.allreduce(sig.received, op=MPI.MAX):
                save_checkpoint(step, tcs_seen)
                raise Interrupted(comm.allreduce(sig.received, op=MPI.MAX))

        stop = trackers.steady_check(params.steady_tol) if trackers else None
        try:
            result = solver.run(on_step=on_step, state=state, stop=stop)
        except (SolverError, CollocationError) as e:
            result = Result(False, len(tcs_seen), tcs_seen, str(e))
        finally:
            if series is not None:
                series.close()
    if result.converged or result.tc:
        save_checkpoint(result.steps, result.tc)
        if write_fields:
            _write_results(solver, outdir, timings)
    summary = _summary(solver, result, timings, state, trackers, bulk_record, outdir)
    trackers = series = None  # they hold the solver
    solver.close()
    atomic_write_json(outdir / "summary.json", summary, comm)
    return summary


def _resumed_state(solver: DLMSolver, outdir: Path, comm: MPI.Comm) -> dict[str, Any]:
    """The checkpoint's state, loaded into the solver's solids, its shifts checked.

    Note:
        Collective.
    """
    state = checkpoint.load(
        outdir / checkpoint.FILENAME,
        [b.u for b in solver.solids],
        [b.ps for b in solver.solids],
        comm,
    )
    logger.info("resuming from step %d", state["step"])
    check_shifts(solver, state)
    return state


def _checkpoint_record(
    solver: DLMSolver,
    params: Parameters,
    step: int,
    tcs: list[float],
    trackers: particles.SolidTrackers | None,
    bulk_record: BulkStress | None,
) -> dict[str, Any]:
    """What a checkpoint holds besides the solids' displacements and pressures."""
    return {
        "step": step,
        "tc": tcs,
        "ref_norm": solver.ref_norm,
        "t": getattr(solver, "t", None),
        "dt": getattr(solver, "dt_now", params.dt),
        "dt_grown_at": getattr(solver, "dt_grown_at", 0),
        "dt_growth": getattr(solver, "dt_growth", []),
        "particles": trackers.as_list() if trackers else None,
        "parameters": params.to_dict(),
        "periodic_shifts": periodic_shifts(solver),
        "bulk": bulk_record.as_dict() if bulk_record else None,
    }


def _write_results(solver: DLMSolver, outdir: Path, timings: Timings) -> None:
    """The field files of the final state and the picture drawn from them.

    Note:
        Collective.
    """
    from fsi_dlm.io.fields import write_fields
    from fsi_dlm.io.picture import render_png

    with timings.phase("output"):
        write_fields(solver, outdir)
        render_png(outdir, outdir / "shear_rate.png")


def _summary(
    solver: DLMSolver,
    result: Result,
    timings: Timings,
    state: dict[str, Any] | None,
    trackers: particles.SolidTrackers | None,
    bulk_record: BulkStress | None,
    outdir: Path,
) -> dict[str, Any]:
    """The summary of the run, with the problem's own results; writes ``particles.csv``.

    Note:
        Collective.
    """
    comm = solver.comm
    summary = make_summary(solver, result, timings)
    summary["resumed_from_step"] = int(state["step"]) if state else None
    extra = getattr(solver.params.module(), "run_summary", None)  # a problem's own (drag_K)
    if extra is not None:
        summary.update(extra(solver.params, summary))
    if bulk_record is not None:
        summary["bulk"] = bulk_record.as_dict()
    if trackers is not None:
        summary["particles"] = trackers.as_list()
        columns = ["name", "t", "x", "y", "area", "theta", "D", "omega"]
        if comm.rank == 0:
            atomic_write_bytes(outdir / "particles.csv", csv_bytes(trackers.csv_rows(), columns))
        comm.Barrier()
    return summary


def periodic_shifts(solver: DLMSolver) -> list[float] | None:
    """The tangential shift of each periodic pair now (sliding frames), for the checkpoint."""
    per = solver.fluid.periodic
    return None if per is None else list(per.shift_at(float(getattr(solver, "t", 0.0) or 0.0)))


def check_shifts(solver: DLMSolver, state: dict[str, Any]) -> None:
    """The checkpoint's shifts are those of this run at the checkpoint's time.

    The shift of a sliding pair is part of the state; this run recomputes it
    from the time (``s_0 + rate t`` modulo the period), so it must agree.

    Raises:
        CheckpointError: If they differ (a changed ``--shift`` or shear rate).
    """
    saved, per = state.get("periodic_shifts"), solver.fluid.periodic
    if saved is None and per is None:
        return
    now = None if per is None else list(per.shift_at(float(state.get("t") or 0.0)))
    if saved is None or now is None or not np.allclose(saved, now, rtol=0, atol=1e-12):
        raise checkpoint.CheckpointError(
            f"the checkpoint's periodic shifts {saved} differ from this run's {now} at its time"
        )


def make_folder(outdir: Path, comm: MPI.Comm) -> None:
    """Create the results folder (rank 0), or raise a one-line :class:`fsi_dlm.errors.ConfigError`.

    Note:
        Collective.
    """
    problem = None
    if comm.rank == 0:
        try:
            outdir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            problem = f"output = {str(outdir)!r}: cannot be created ({e.strerror or e})"
    problem = comm.bcast(problem, root=0)
    if problem:
        raise ConfigError(problem)
