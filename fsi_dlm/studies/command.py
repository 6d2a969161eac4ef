# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``study`` command: ``python -m fsi_dlm study NAME``.

``NAME`` is one of the paper's studies (Figs. 2-9, :mod:`fsi_dlm.studies.paper`),
or ``particle`` (:mod:`fsi_dlm.studies.particle`), ``viscoelastic``
(:mod:`fsi_dlm.studies.viscoelastic`) or ``suspension``
(:mod:`fsi_dlm.studies.suspension`), each of which has its own ``main``.
"""

import argparse
import logging
from pathlib import Path

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.simulation.case import Interrupted, setup_logging
from fsi_dlm.simulation.command import parse_petsc_options
from fsi_dlm.spec.problem import SETS
from fsi_dlm.studies.paper import run_study
from fsi_dlm.studies.paper_cases import STUDIES, study_cases
from fsi_dlm.studies.particle_cases import PARTS as PARTICLE_PARTS

__all__ = ["add_arguments", "main"]

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``study``."""
    parser.add_argument(
        "name",
        choices=[*STUDIES, "particle", "viscoelastic", "suspension"],
        help="the study to run",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="particle, viscoelastic: tiny cases, about a minute (a test)",
    )
    parser.add_argument(
        "--parts",
        default=argparse.SUPPRESS,
        metavar="P[,P...]",
        help="particle: the groups to run, of " + ", ".join(PARTICLE_PARTS) + "; viscoelastic: "
        "cylinder, bar (default all)",
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=argparse.SUPPRESS,
        help="study folder; cases go to OUTPUT/cases/<case-id>/ (default results/studies/NAME)",
    )
    parser.add_argument(
        "--figures",
        type=Path,
        default=argparse.SUPPRESS,
        help="where the PNG figures and CSV/JSON tables go (default: OUTPUT)",
    )
    parser.add_argument(
        "--steady",
        action="store_true",
        help="solve every case's fixed point directly (not for the dt study)",
    )
    parser.add_argument(
        "--sets",
        nargs="+",
        default=argparse.SUPPRESS,
        metavar="SET",
        help="sets of Table 1 to run: " + ", ".join(SETS) + " (default all)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=10,
        metavar="N",
        help="checkpoint each case every N pseudo-time steps",
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="write the tables but draw no PNGs"
    )
    parser.add_argument(
        "--petsc-options",
        default=argparse.SUPPRESS,
        help="PETSc options for the solver, as for 'run' (prefix fsi_dlm_ added; default none)",
    )
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    verbosity.add_argument("--verbose", action="store_true", help="log debug messages too")


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study``.

    Returns:
        0 when every case converged or was refused as too dense (a result of
        the ratio study); 3 when another case failed; 128 + signal number
        when interrupted (rerun the same command to continue).
    """
    if args.name == "particle":  # a free particle in shear and elongation, its own module
        from fsi_dlm.studies import particle as study_particle

        return study_particle.main(args)
    if args.name == "viscoelastic":  # Oldroyd-B: confined cylinder and bar against Wi
        from fsi_dlm.studies import viscoelastic as study_viscoelastic

        return study_viscoelastic.main(args)
    if args.name == "suspension":  # suspensions in the sliding frame, its own module
        from fsi_dlm.studies import suspension as study_suspension

        return study_suspension.main(args)
    return _paper_main(args)


def _paper_main(args: argparse.Namespace) -> int:
    """``study NAME`` for a study of the paper (:data:`fsi_dlm.studies.paper_cases.STUDIES`)."""
    comm = MPI.COMM_WORLD
    sets = None
    if getattr(args, "sets", None) is not None:
        sets = [s for item in args.sets for s in item.split(",") if s]
    output, figures = getattr(args, "output", None), getattr(args, "figures", None)
    petsc_options = parse_petsc_options(getattr(args, "petsc_options", "") or "")
    if args.checkpoint_every < 0:
        raise ConfigError(f"checkpoint-every = {args.checkpoint_every}: must be >= 0")
    outdir = output if output is not None else Path("results/studies") / args.name
    for name, folder in (("output", outdir), ("figures", figures)):
        bad = folder is not None and folder.exists() and not folder.is_dir()
        if comm.bcast(bad if comm.rank == 0 else None, root=0):
            raise ConfigError(f"{name} = {str(folder)!r}: exists and is not a folder")
    study_cases(args.name, sets, args.steady)  # validate before any work
    setup_logging(args.quiet, args.verbose, comm)
    try:
        record = run_study(
            args.name,
            outdir,
            comm,
            sets=sets,
            steady=args.steady,
            figures_dir=figures,
            petsc_options=petsc_options,
            checkpoint_every=args.checkpoint_every,
            draw=not args.no_figures,
        )
    except Interrupted as e:
        logger.warning(
            "interrupted by %s: finished cases and a checkpoint of the current one are in %s; "
            "rerun the same command to continue",
            e,
            outdir,
        )
        return 128 + e.signum
    except checkpoint.CheckpointError as e:
        raise ConfigError(str(e)) from None
    failed = record["conclusions"]["not_converged"]
    if failed:
        logger.error("study %s: not converged: %s", args.name, ", ".join(failed))
        return 3
    return 0
