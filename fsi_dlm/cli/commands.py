# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Command line: ``python -m fsi_dlm <command> ...``.

Each command lives in its own module, which provides
``add_arguments(parser)`` and ``main(args) -> int``; this file only
dispatches. Bad input raises :class:`fsi_dlm.errors.ConfigError`, which is
printed as one line (on rank 0) with exit code 2 and no traceback.
"""

import argparse
import importlib
import inspect
import re
import sys

from mpi4py import MPI

from fsi_dlm.errors import ConfigError, ConfigErrorParser
from fsi_dlm.io.files import cannot_create

__all__ = ["COMMANDS", "main"]

#: command name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("fsi_dlm.simulation.command", "run the DLM/FD solver for one parameter set"),
    "problems": ("fsi_dlm.problems.loader", "list the built-in problems, a line each"),
    "study": (
        "fsi_dlm.studies.command",
        "run a parameter study of the paper (Figs. 2-9), four sets",
    ),
    "reference": (
        "fsi_dlm.reference.command",
        "body-fitted reference solution (linearised steady state)",
    ),
    "convergence": (
        "fsi_dlm.studies.convergence",
        "DLM/FD vs body-fitted on refined mesh pairs, rates",
    ),
    "compare": (
        "fsi_dlm.reference.compare",
        "a run's solid displacements against a body-fitted reference",
    ),
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser with every command's options (a problem's own options from ``argv``)."""
    parser = ConfigErrorParser(prog="fsi_dlm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=ConfigErrorParser)
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(
            name,
            help=help_,
            description=help_,
            formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        )
        add = importlib.import_module(module).add_arguments
        if "argv" in inspect.signature(add).parameters:
            add(p, argv if argv and argv[0] == name else None)
        else:
            add(p)
    return parser


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--solid -5x25`` -> ``--solid=-5x25``.

    argparse takes a token such as ``-5x25`` for an unknown option and so
    would report "expected one argument" instead of the bad value; attached
    to its option, the value reaches validation, which names it.
    """
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if prev.startswith("--") and "=" not in prev and re.match(r"^-[\d.]", tok):
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


def _check_output_folder(args: argparse.Namespace, comm: MPI.Comm) -> None:
    """Refuse, before any work, an ``--output`` folder that cannot be created (every command).

    Raises:
        ConfigError: Naming the folder and why.
    """
    out = getattr(args, "output", None)
    if out is None:
        return
    why = cannot_create(out) if comm.rank == 0 else None
    why = comm.bcast(why, root=0)
    if why:
        raise ConfigError(f"output = {str(out)!r}: cannot be created ({why})")


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code."""
    comm = MPI.COMM_WORLD
    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = build_parser(argv).parse_args(argv)
        _check_output_folder(args, comm)
        return int(importlib.import_module(COMMANDS[args.command][0]).main(args) or 0)
    except ConfigError as e:
        if comm.rank == 0:
            print(f"fsi_dlm: error: {e}", file=sys.stderr)
        return 2
