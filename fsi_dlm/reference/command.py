# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``reference`` command: the channel-bar reference, or ``--problem NAME`` for any other.

``python -m fsi_dlm reference [--cells-per-unit N ...]`` solves the paper's
linearised steady problem body-fitted (:mod:`fsi_dlm.reference.channel_bar`);
``python -m fsi_dlm reference --problem NAME [OPTIONS]`` the generic reference
of any problem (:mod:`fsi_dlm.reference.generic`). :func:`run` runs the
command from inside the program, as the studies do.
"""

import argparse
import logging
from pathlib import Path

from mpi4py import MPI

from fsi_dlm.errors import ConfigError, ConfigErrorParser
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.channel_bar import (
    PARAMETER_OPTIONS,
    grid_cells,
    solve_reference,
    write_summary,
)
from fsi_dlm.reference.channel_bar_steps import ELEMENTS
from fsi_dlm.reference.common import prepare_output
from fsi_dlm.reference.generic import main_problem
from fsi_dlm.timing import Timings

__all__ = ["add_arguments", "main", "run"]

logger = logging.getLogger("fsi_dlm.reference.channel_bar")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m fsi_dlm reference``."""
    defaults = Parameters()
    parser.add_argument(
        "--cells-per-unit",
        type=str,
        default="160",
        metavar="N",
        help="grid cells per unit length; the bar edges must be on grid lines",
    )
    for flag, (name, help_) in PARAMETER_OPTIONS.items():
        parser.add_argument(
            flag,
            dest=name,
            type=str,
            default=argparse.SUPPRESS,
            metavar=name.upper(),
            help=f"{help_} (default {getattr(defaults, name)})",
        )
    for which in ("fluid", "solid"):
        parser.add_argument(
            f"--{which}-element",
            choices=list(ELEMENTS),
            default="TH",
            help=f"{which} element pair: " + "; ".join(f"{k}: {v}" for k, v in ELEMENTS.items()),
        )
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("results/reference"),
        help="results folder (summary.json)",
    )
    parser.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    parser.add_argument(
        "--problem",
        nargs=argparse.REMAINDER,
        default=None,
        metavar="NAME [OPTIONS]",
        help="the generic body-fitted reference of any problem (a built-in name or a .py "
        "file); every word after NAME is an option of the problem, or --h H, --h-solid H, "
        "--output DIR (fsi_dlm.reference.generic; --problem NAME --help lists them)",
    )
    parser.add_argument(
        "--h", default=argparse.SUPPRESS, metavar="H", help="mesh size of --problem's reference"
    )


def _parameters(args: argparse.Namespace) -> tuple[Parameters, int]:
    values = {
        name: getattr(args, name)
        for name, _ in PARAMETER_OPTIONS.values()
        if getattr(args, name, None) is not None
    }
    params = Parameters.from_dict(values, source="command line")
    text = str(args.cells_per_unit)
    if not text.strip().isdigit() or int(text) < 1:
        raise ConfigError(f"cells-per-unit = {text!r}: must be a positive integer")
    return params, int(text)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm reference``; returns the exit code."""
    if getattr(args, "problem", None) is not None:
        legacy = [f for f, (k, _) in PARAMETER_OPTIONS.items() if hasattr(args, k)]
        legacy += ["--cells-per-unit"] * (args.cells_per_unit != "160")
        legacy += [
            f"--{w}-element" for w in ("fluid", "solid") if getattr(args, f"{w}_element") != "TH"
        ]
        return main_problem(args, legacy)
    if hasattr(args, "h"):
        raise ConfigError(
            "--h: is the mesh size of --problem's reference; this one takes --cells-per-unit"
        )
    comm = MPI.COMM_WORLD
    level = logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(
        level=level if comm.rank == 0 else logging.ERROR,
        format="%(asctime)s fsi_dlm: %(message)s",
        datefmt="%H:%M:%S",
        force=True,
    )
    timings = Timings()
    params, cells = _parameters(args)
    grid_cells(params, cells)
    prepare_output(args.output, comm)
    logger.info(
        "body-fitted reference: %d cells per unit length, fluid %s, solid %s, %d process(es)",
        cells,
        args.fluid_element,
        args.solid_element,
        comm.size,
    )
    result = solve_reference(
        params,
        cells,
        comm,
        fluid_element=args.fluid_element,
        solid_element=args.solid_element,
        timings=timings,
    )
    top, f = result["top_left"], result["force_on_bar"]
    logger.info(
        "%d unknowns; top-left |u| = %.6e (ux %.4e, uy %.4e); force on bar (%.6f, %.6f)",
        result["dofs"]["total"],
        top["du"],
        top["ux"],
        top["uy"],
        f["x"],
        f["y"],
    )
    summary = write_summary(args.output, params, result, comm)
    if "against_shipped_reference" in summary:
        c = summary["against_shipped_reference"]
        logger.info(
            "against the shipped reference: top-left %+.3e, max over y >= 0.05 %.3e",
            c["top_left"],
            c["max_profile"],
        )
    logger.info("%.1f s; results in %s", result["timings"]["total_s"], args.output / "summary.json")
    return 0


def run(argv: list[str]) -> int:
    """``python -m fsi_dlm reference ARGV`` from inside the program; returns the exit code.

    Raises:
        ConfigError: A bad value in ``argv``.
    """
    parser = ConfigErrorParser(prog="fsi_dlm reference")
    add_arguments(parser)
    return main(parser.parse_args(argv))
