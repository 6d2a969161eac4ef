# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``run`` command: its options, the parameters they resolve to, and its entry point.

``python -m fsi_dlm run`` runs one case (:func:`fsi_dlm.simulation.case.run_case`)
into a results folder, which holds:

- ``config.toml``: the resolved parameters (rerun with ``--config``);
- ``summary.json``: convergence history, unknowns, timings, the left-side
  profile of Figs. 2-4, the top-left displacement and the force on the bar
  (:mod:`fsi_dlm.simulation.summary`);
- ``checkpoint.npz``: the pseudo-time state, for ``--resume``;
- the field files (XDMF, VTX and VTK for ParaView) and a PNG picture (see
  :mod:`fsi_dlm.io.fields`).

Every file is written atomically. Exit codes: 0 converged, 2 bad input,
3 numerical failure (the summary says why), 130/143 interrupted by
SIGINT/SIGTERM after writing a checkpoint.
"""

import argparse
import logging
import os
import shlex
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm import problems
from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import cannot_create
from fsi_dlm.problems.parameters import DEFAULT_PROBLEM, ENGINE_DEFAULTS, Parameters, load_toml
from fsi_dlm.simulation.case import Interrupted, run_case, setup_logging
from fsi_dlm.spec.problem import SETS

__all__ = [
    "ENGINE_OPTIONS",
    "RESULT_FILES",
    "add_arguments",
    "check_output",
    "main",
    "parse_petsc_options",
    "resolve_parameters",
    "selected_problem",
]

logger = logging.getLogger("fsi_dlm")

#: The options every problem has, as ``{option: (engine option, help)}``.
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

#: The files that mark a folder as holding results (``--overwrite`` or ``--resume`` needed).
RESULT_FILES = ("summary.json", "config.toml", checkpoint.FILENAME)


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


def add_arguments(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> None:
    """The options of ``run``: the engine's, then those of the problem ``argv`` names."""
    module = problems.load(selected_problem(argv))
    _engine_arguments(parser, module)
    _problem_arguments(parser, module)
    _run_arguments(parser)


def _engine_arguments(parser: argparse.ArgumentParser, module) -> None:
    """``--problem`` and the options every problem has (:data:`ENGINE_OPTIONS`)."""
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


def _problem_arguments(parser: argparse.ArgumentParser, module) -> None:
    """The problem's own parameters, as a group of options."""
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


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    """How to solve, where to write, what to keep, how much to log."""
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
        help="write the fields as a time series (XDMF and VTK) every N steps (0: off)",
    )
    parser.add_argument(
        "--no-fields",
        action="store_true",
        help="skip the field files (XDMF, VTX, VTK) and the PNG (summary only)",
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


def _resumed_parameters(args: argparse.Namespace) -> Parameters:
    """The parameters of the run in ``args.resume`` (its ``config.toml``), steps or end changed.

    Raises:
        ConfigError: If the folder holds no run, or options other than
            ``--max-steps`` and ``--t-end`` were given.
    """
    outdir = args.resume
    if not (outdir / "config.toml").exists() or not (outdir / checkpoint.FILENAME).exists():
        raise ConfigError(f"resume = {str(outdir)!r}: no config.toml and checkpoint.npz there")
    given = [n for n in _option_names(args) if n not in ("max_steps", "t_end")]
    if getattr(args, "problem", None) is not None:
        given.append("problem")
    if given or getattr(args, "config", None) is not None:
        raise ConfigError(
            f"resume = {str(outdir)!r}: the run's parameters come from its config.toml; "
            f"only --max-steps and --t-end may change (got {(given or ['config'])[0]})"
        )
    values = load_toml(outdir / "config.toml")
    for name in ("max_steps", "t_end"):  # a run may be continued further
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    return Parameters.from_dict(values, source=f"{outdir}/config.toml")


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm run``."""
    comm = MPI.COMM_WORLD
    petsc_options = parse_petsc_options(args.petsc_options or "")
    supplied = {k for k, v in vars(args).items() if v is not None}
    if "resume" in supplied:
        params = _resumed_parameters(args)
        outdir = args.resume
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
    return _report(summary, params, outdir, time.perf_counter() - t0, comm)


def _report(
    summary: dict[str, Any], params: Parameters, outdir: Path, seconds: float, comm: MPI.Comm
) -> int:
    """Log how the run ended (converged, finished or not converged); the exit code, 0 or 3."""
    top = summary["top_left"]
    if summary["converged"] and not top:
        logger.info(
            "%s in %d steps; largest |u|: %s; %.1f s; results in %s",
            "finished" if params.t_end is not None else "converged",
            summary["steps"],
            ", ".join(f"{r['name']} {r['max_displacement']:.4e}" for r in summary["solids"]),
            seconds,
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
            seconds,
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
