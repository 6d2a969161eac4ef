# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``run`` command: one DLM/FD simulation, from parameters to a results folder.

A results folder holds:

- ``config.toml``: the resolved parameters (rerun with ``--config``);
- ``summary.json``: convergence history, unknowns, timings, the left-side
  profile of Figs. 2-4, the top-left displacement and the force on the bar;
- ``checkpoint.npz``: the pseudo-time state, for ``--resume``;
- the XDMF fields and a PNG picture (see :mod:`fsi_dlm.io.fields`).

Every file is written atomically. Exit codes: 0 converged, 2 bad input,
3 numerical failure (the summary says why), 130/143 interrupted by
SIGINT/SIGTERM after writing a checkpoint.
"""

import argparse
import importlib.util
import logging
import os
import shlex
import signal
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

import dolfinx
from fsi_dlm import __version__, problems
from fsi_dlm.diagnostics import particles
from fsi_dlm.diagnostics.bulk import BulkStress
from fsi_dlm.diagnostics.profiles import force_on_solid, max_displacement, side_profile
from fsi_dlm.engine.result import Result, SolverError
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.errors import ConfigError
from fsi_dlm.fem.coupling import CollocationError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    cannot_create,
    csv_bytes,
    to_toml,
)
from fsi_dlm.problems.parameters import DEFAULT_PROBLEM, ENGINE_DEFAULTS, Parameters, load_toml
from fsi_dlm.spec.problem import SETS
from fsi_dlm.timing import Timings

__all__ = ["Interrupted", "add_arguments", "main", "resolve_parameters", "run_case"]

logger = logging.getLogger("fsi_dlm")

#: option -> (engine option, help): the options every problem has
ENGINE_OPTIONS: dict[str, tuple[str, str]] = {
    "--set": (
        "set",
        "set of Table 1 (each solid's multipliers and fluid stress): " + ", ".join(SETS),
    ),
    "--dt": ("dt", "pseudo-time step"),
    "--tol": ("tol", "convergence tolerance on t_c (eq. 30)"),
    "--max-steps": ("max_steps", "maximum pseudo-time steps (or steady passes)"),
    "--solver": ("solver", "linear solver: lu (factorise each step), reuse, blr"),
    "--steady-tol": (
        "steady_tol",
        "physical time: stop once the free solids' D and theta "
        "change by less than this per unit time",
    ),
    "--t-end": (
        "t_end",
        "run in physical time to T_END (free particles) instead of to a steady state",
    ),
}


def selected_problem(argv: list[str] | None) -> str:
    """The problem named by ``--problem`` in ``argv``, else by ``--config``/``--resume``'s file.

    The parser needs it before parsing: each problem has its own options.
    """
    argv = list(argv or [])

    def value(flag: str) -> str | None:
        for i, tok in enumerate(argv):
            if tok == flag and i + 1 < len(argv):
                return argv[i + 1]
            if tok.startswith(flag + "="):
                return tok.split("=", 1)[1]
        return None

    name = value("--problem")
    if name is not None:
        return name
    for flag, file in (("--config", None), ("--resume", "config.toml")):
        path = value(flag)
        if path is None:
            continue
        try:
            data = load_toml(Path(path) / file if file else path)
        except ConfigError:
            return DEFAULT_PROBLEM  # reported when the file is read for real
        prob = data.get("problem", DEFAULT_PROBLEM)
        return str(prob.get("name", DEFAULT_PROBLEM) if isinstance(prob, dict) else prob)
    return DEFAULT_PROBLEM


RESULT_FILES = ("summary.json", "config.toml", checkpoint.FILENAME)


class Interrupted(Exception):  # noqa: N818
    """SIGINT or SIGTERM arrived; a checkpoint has been written."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def add_arguments(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> None:
    """The options of ``run``: the engine's, then those of the problem ``argv`` names."""
    name = selected_problem(argv)
    module = problems.load(name)
    engine_defaults = {**ENGINE_DEFAULTS, **getattr(module, "ENGINE_DEFAULTS", {})}
    parser.add_argument(
        "--problem",
        default=argparse.SUPPRESS,
        metavar="NAME_OR_FILE",
        help=f"a built-in problem ({', '.join(problems.BUILTIN)}) or a problem file "
        f"(default {DEFAULT_PROBLEM}); its options follow below",
    )
    for flag, (dest, help_) in ENGINE_OPTIONS.items():
        parser.add_argument(
            flag,
            dest=dest,
            type=str,
            default=argparse.SUPPRESS,  # absent unless given: the config file may set it
            metavar=dest.upper(),
            help=f"{help_} (default {engine_defaults.get(dest)})",
        )
    group = parser.add_argument_group(f"options of the problem {module.NAME!r}")
    defaults = problems.plain(module, {})
    for p in module.PARAMETERS:
        default = defaults.get(p.name, "none")
        choices = f"; one of {', '.join(p.choices)}" if p.choices else ""
        group.add_argument(
            p.option,
            dest=p.name,
            type=str,
            default=argparse.SUPPRESS,
            metavar=p.name.upper(),
            help=f"{p.help}{choices} (default {default})",
        )
    parser.add_argument(
        "--steady",
        dest="steady",
        action="store_const",
        const=True,
        default=argparse.SUPPRESS,
        help="solve the fixed point directly instead of pseudo-time stepping",
    )
    parser.add_argument(
        "--no-geometry-update",
        dest="geometry_update",
        action="store_const",
        const=False,
        default=argparse.SUPPRESS,
        help="keep the multiplier points at the undeformed bar (linearised problem)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=argparse.SUPPRESS,
        help="TOML file of parameters (options override it)",
    )
    parser.add_argument("--output", type=Path, default=Path("results/run"), help="results folder")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="allow writing into a folder that already holds results",
    )
    parser.add_argument(
        "--resume",
        type=Path,
        default=argparse.SUPPRESS,
        metavar="DIR",
        help="continue the run in DIR from its last checkpoint",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=10,
        metavar="N",
        help="write a checkpoint every N pseudo-steps (0: only at the end)",
    )
    parser.add_argument(
        "--save-every",
        type=int,
        default=0,
        metavar="N",
        help="write the fields as an XDMF time series every N steps (0: off)",
    )
    parser.add_argument(
        "--no-fields", action="store_true", help="skip the XDMF fields and the PNG (summary only)"
    )
    parser.add_argument(
        "--petsc-options",
        default=os.environ.get("FSI_DLM_PETSC_OPTIONS", ""),
        help="PETSc options for the solver, e.g. '-ksp_view -mat_mumps_icntl_4 2' "
        "(prefix fsi_dlm_ added; also $FSI_DLM_PETSC_OPTIONS)",
    )
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    verbosity.add_argument("--verbose", action="store_true", help="log debug messages too")


def parse_petsc_options(text: str) -> dict[str, str]:
    """``'-a 1 -b -c x'`` -> ``{'a': '1', 'b': '', 'c': 'x'}``.

    Raises:
        ConfigError: On a token that is neither an option nor its value.
    """
    out: dict[str, str] = {}
    key = None
    for tok in shlex.split(text):
        if tok.startswith("-") and not _is_number(tok):
            key = tok.lstrip("-")
            out[key] = ""
        elif key is not None and out[key] == "":
            out[key] = tok
        else:
            raise ConfigError(f"petsc-options = {text!r}: unexpected token {tok!r}")
    return out


def _is_number(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _option_names(args: argparse.Namespace) -> list[str]:
    """The engine options and problem parameters given on the command line."""
    module = problems.load(getattr(args, "problem", None) or selected_problem(None))
    names = [dest for dest, _ in ENGINE_OPTIONS.values()]
    names += [p.name for p in module.PARAMETERS]
    return [n for n in names + ["steady", "geometry_update"] if getattr(args, n, None) is not None]


def resolve_parameters(args: argparse.Namespace) -> Parameters:
    """Defaults, then the ``--config`` file, then explicit options; validated.

    Raises:
        ConfigError: On a bad file, key or value.
    """
    values: dict[str, Any] = {}
    source = "command line"
    if getattr(args, "config", None) is not None:
        values.update(load_toml(args.config))
        Parameters.from_dict(dict(values), source=f"config = {str(args.config)!r}")
        source = f"config = {str(args.config)!r} with command-line options"
    given = {n: getattr(args, n) for n in _option_names(args)}
    if getattr(args, "problem", None) is not None:
        if values.get("problem") not in (None, args.problem) and not (
            isinstance(values.get("problem"), dict)
            and values["problem"].get("name") == args.problem
        ):
            values = {k: v for k, v in values.items() if k in ENGINE_DEFAULTS}
        values["problem"] = args.problem
    if isinstance(values.get("problem"), dict):
        table = dict(values.pop("problem"))
        values["problem"] = table.pop("name", DEFAULT_PROBLEM)
        values.update(table)
    values.update(given)
    return Parameters.from_dict(values, source=source)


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


def check_output(outdir: Path, overwrite: bool, comm: MPI.Comm) -> None:
    """Refuse a results folder that cannot be created or already holds results.

    Creates nothing: the folder is made only once the run has been set up.

    Raises:
        ConfigError: Naming the folder and why.

    Note:
        Collective.
    """
    problem = None
    if comm.rank == 0:
        why = cannot_create(outdir)
        if why:
            problem = f"output = {str(outdir)!r}: cannot be created ({why})"
        elif outdir.is_dir() and not os.access(outdir, os.W_OK | os.X_OK):
            problem = f"output = {str(outdir)!r}: not writable"
        elif outdir.is_dir() and not overwrite:
            found = [f for f in RESULT_FILES if (outdir / f).exists()]
            if found:
                problem = (
                    f"output = {str(outdir)!r}: already holds results ({found[0]}); "
                    "pass --overwrite to replace them or --resume to continue"
                )
    problem = comm.bcast(problem, root=0)
    if problem:
        raise ConfigError(problem)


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
        save_every: XDMF time series every N steps (0: off).
        write_fields: Write the XDMF fields and the PNG at the end.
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
    state = None
    if resume:
        state = checkpoint.load(
            outdir / checkpoint.FILENAME,
            [b.u for b in solver.solids],
            [b.ps for b in solver.solids],
            comm,
        )
        logger.info("resuming from step %d", state["step"])
        check_shifts(solver, state)
    trackers = None
    if any(b.spec.pinned is None for b in solver.solids):
        trackers = particles.SolidTrackers(solver, state.get("particles") if state else None)
    frame = solver.fluid.periodic is not None and solver.fluid.periodic.shear_rate
    bulk_record = BulkStress(solver, state.get("bulk") if state else None) if frame else None
    output = _output_module() if write_fields else None
    series = output.FieldSeries(solver, outdir, save_every) if (output and save_every) else None

    def save_checkpoint(step: int, tcs: list[float]) -> None:
        with timings.phase("checkpoint"):
            checkpoint.save(
                outdir / checkpoint.FILENAME,
                [b.u for b in solver.solids],
                [b.ps for b in solver.solids],
                {
                    "step": step,
                    "tc": tcs,
                    "ref_norm": solver.ref_norm,
                    "t": getattr(solver, "t", None),
                    "dt": getattr(solver, "dt_now", params.dt),
                    "particles": trackers.as_list() if trackers else None,
                    "parameters": params.to_dict(),
                    "periodic_shifts": periodic_shifts(solver),
                    "bulk": bulk_record.as_dict() if bulk_record else None,
                },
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
    if write_fields and output is not None and (result.converged or result.tc):
        with timings.phase("output"):
            output.write_fields(solver, outdir)
            output.render_png(outdir, outdir / "shear_rate.png")
    summary = make_summary(solver, result, timings)
    summary["resumed_from_step"] = int(state["step"]) if state else None
    extra = getattr(params.module(), "run_summary", None)  # a problem's own results (drag_K)
    if extra is not None:
        summary.update(extra(params, summary))
    if bulk_record is not None:
        summary["bulk"] = bulk_record.as_dict()
    if trackers is not None:
        summary["particles"] = trackers.as_list()
        columns = ["name", "t", "x", "y", "area", "theta", "D", "omega"]
        if comm.rank == 0:
            atomic_write_bytes(outdir / "particles.csv", csv_bytes(trackers.csv_rows(), columns))
        comm.Barrier()
    trackers = series = None  # they hold the solver
    solver.close()
    atomic_write_json(outdir / "summary.json", summary, comm)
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
    """Create the results folder (rank 0), or raise a one-line :class:`ConfigError`.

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


def _output_module():
    """:mod:`fsi_dlm.io.fields` (XDMF and PNG writers)."""
    if importlib.util.find_spec("fsi_dlm.io.fields") is None:  # pragma: no cover
        return None
    return importlib.import_module("fsi_dlm.io.fields")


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
        "parameters": p.to_dict(),
        "dofs": solver.dofs(),
        "mpi_size": solver.comm.size,
        "timings": timings.as_dict(),
        "linear_solver": {
            "strategy": p.solver,
            "factorisations": solver.factorisations,
            "krylov_iterations": solver.krylov_iterations,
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


#: The last this many pass (step) changes t_c in ``summary.json``'s ``residual_history``.
HISTORY = 10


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


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm run``."""
    comm = MPI.COMM_WORLD
    petsc_options = parse_petsc_options(args.petsc_options or "")
    supplied = {k for k, v in vars(args).items() if v is not None}
    if "resume" in supplied:
        outdir = args.resume
        if not (outdir / "config.toml").exists() or not (outdir / checkpoint.FILENAME).exists():
            raise ConfigError(f"resume = {str(outdir)!r}: no config.toml and checkpoint.npz there")
        given = [n for n in _option_names(args) if n not in ("max_steps", "t_end")]
        if getattr(args, "problem", None) is not None:
            given.append("problem")
        if given or "config" in supplied:
            raise ConfigError(
                f"resume = {str(outdir)!r}: the run's parameters come from its config.toml; "
                f"only --max-steps and --t-end may change (got {(given or ['config'])[0]})"
            )
        values = load_toml(outdir / "config.toml")
        for name in ("max_steps", "t_end"):  # a run may be continued further
            if getattr(args, name, None) is not None:
                values[name] = getattr(args, name)
        params = Parameters.from_dict(values, source=f"{outdir}/config.toml")
    else:
        params = resolve_parameters(args)
        outdir = args.output
        check_output(outdir, args.overwrite, comm)
    setup_logging(args.quiet, args.verbose, comm)
    t0 = time.perf_counter()
    try:
        summary = run_case(
            params,
            outdir,
            comm,
            petsc_options=petsc_options,
            checkpoint_every=args.checkpoint_every,
            save_every=args.save_every,
            write_fields=not args.no_fields,
            resume="resume" in supplied,
        )
    except Interrupted as e:
        logger.warning(
            "interrupted by %s: checkpoint written to %s; continue with "
            "'python -m fsi_dlm run --resume %s'",
            e,
            outdir,
            outdir,
        )
        return 128 + e.signum
    except checkpoint.CheckpointError as e:
        raise ConfigError(str(e)) from None
    top = summary["top_left"]
    if summary["converged"] and not top:
        logger.info(
            "%s in %d steps; largest |u|: %s; %.1f s; results in %s",
            "finished" if params.t_end is not None else "converged",
            summary["steps"],
            ", ".join(f"{r['name']} {r['max_displacement']:.4e}" for r in summary["solids"]),
            time.perf_counter() - t0,
            outdir,
        )
        return 0
    if summary["converged"]:
        logger.info(
            "converged in %d %s; top-left |u| = %.6e (ux %.4e, uy %.4e); %.1f s; results in %s",
            summary["steps"],
            "passes" if params.steady else "steps",
            top.get("du", float("nan")),
            top.get("ux", float("nan")),
            top.get("uy", float("nan")),
            time.perf_counter() - t0,
            outdir,
        )
        return 0
    if comm.rank == 0:  # the other ranks log errors too; this one is collective knowledge
        history = ", ".join(f"{t:.3e}" for t in summary["residual_history"])
        model = ""
        if "conformation" in summary:
            changes = ", ".join(f"{t:.3e}" for t in summary["polymer_change_history"])
            model = f"Oldroyd-B at Wi = {params.wi:g}; "
            history += f"; tau change of the last updates: {changes}"
        kept = summary["fields_step"]
        logger.error(
            "not converged: %s; %slast t_c: %s (state %sin %s)",
            summary["reason"],
            model,
            history,
            f"of {'pass' if params.steady else 'step'} {kept} " if kept is not None else "so far ",
            outdir,
        )
    return 3
