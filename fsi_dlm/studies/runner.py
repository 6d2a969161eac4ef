# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Running the cases of ``study particle``, ``study suspension`` and ``study viscoelastic``.

What the three studies share: a :class:`Case` (a problem's parameter values
and what the analysis needs to know), run with
:func:`fsi_dlm.simulation.case.run_case` into ``DIR/cases/<id>/`` or read back
when its ``summary.json`` holds the same parameters (:func:`run_or_load`,
continued from its checkpoint when it was interrupted), a body-fitted
reference computed through ``python -m fsi_dlm reference`` or read back
(:func:`body_fitted_reference`), and the command front
(:func:`run_study_command`, :func:`parse_parts`, :func:`failed_status`).
"""

import argparse
import dataclasses
import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import atomic_write_bytes, read_json
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference import command as reference_command
from fsi_dlm.simulation.case import Interrupted, run_case, setup_logging

__all__ = [
    "Case",
    "as_json",
    "body_fitted_reference",
    "failed_status",
    "parse_parts",
    "run_or_load",
    "run_study_command",
    "same_parameters",
]

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a study (``particle``, ``suspension``).

    Attributes:
        id: Folder name under ``DIR/cases``.
        group: Part of the study it belongs to (a ``--parts`` name).
        values: Parameters (``Parameters.from_dict``).
        info: What the analysis needs to know (mesh label, Ca, box, dt).
        fields: Write the final fields (and a time series every ``save_every`` steps).
        save_every: XDMF time series every N steps (0: none).
    """

    id: str
    group: str
    values: dict[str, Any]
    info: dict[str, Any]
    fields: bool = False
    save_every: int = 0


def as_json(d: dict[str, Any]) -> dict[str, Any]:
    """``d`` as it reads back from JSON (tuples as lists): what a ``summary.json`` holds."""
    return json.loads(json.dumps(d))


def _files_present(folder: Path, case: Case) -> bool:
    names = ["fluid.h5", "solid_deformed.h5"] + (["series_solid.h5"] if case.save_every else [])
    return all((folder / n).exists() for n in names)


def same_parameters(stored: Any, expected: dict[str, Any], problem: str) -> bool:
    """Whether a stored run's parameters are ``expected``.

    A parameter the stored run does not name (a problem parameter added
    since, e.g. ``shear-frame``'s ``sliding_pairing``) matches when
    ``expected`` holds its default: a new parameter's default keeps the
    behaviour from before it.
    """
    if not isinstance(stored, dict) or stored == expected:
        return isinstance(stored, dict)
    if set(stored) - set(expected):
        return False
    defaults = as_json(Parameters(problem=problem).to_dict())
    missing = set(expected) - set(stored)
    if any(k not in defaults or defaults[k] != expected[k] for k in missing):
        return False
    return all(stored[k] == expected[k] for k in stored)


def run_or_load(case: Case, folder: Path, comm: MPI.Comm) -> tuple[dict[str, Any], bool]:
    """The case's summary: read back when done with these parameters, else run (or resume)."""
    params = Parameters.from_dict(case.values, source=f"particle study case {case.id}")
    expected = as_json(params.to_dict())
    summary = read_json(folder / "summary.json", comm)
    if summary is not None:
        if not same_parameters(summary.get("parameters"), expected, params.problem):
            raise ConfigError(
                f"{folder}: holds a run with other parameters than case {case.id}; "
                "remove the folder or use another --output"
            )
        ok = (not case.fields or _files_present(folder, case)) if comm.rank == 0 else None
        if comm.bcast(ok, root=0):
            return summary, True
    resume = None
    if comm.rank == 0:
        resume = summary is None and (folder / checkpoint.FILENAME).exists()
        stamp = read_json(folder / "study_case.json", MPI.COMM_SELF)
        resume = resume and same_parameters(stamp, expected, params.problem)
        if not resume:  # what a checkpoint left here belongs to
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(folder / "study_case.json", json.dumps(expected).encode())
    resume = bool(comm.bcast(resume, root=0))
    if resume:
        logger.info("continuing %s from its checkpoint", case.id)
    summary = run_case(
        params,
        folder,
        comm,
        checkpoint_every=10,
        save_every=case.save_every,
        write_fields=case.fields,
        resume=resume,
    )
    return summary, False


def body_fitted_reference(
    name: str, argv: list[str], folder: Path, comm: MPI.Comm, quiet: bool
) -> dict:
    """The body-fitted reference ``name``: read back when its arguments match, else computed."""
    stamp = read_json(folder / "study_args.json", comm)
    summary = read_json(folder / "summary.json", comm)
    if summary is not None and stamp == argv:
        return summary
    logger.info("reference %s: python -m fsi_dlm reference %s", name, " ".join(argv))
    rc = reference_command.run([*argv, "--output", str(folder), *(["--quiet"] if quiet else [])])
    setup_logging(quiet, False, comm)
    if rc != 0:
        raise RuntimeError(f"reference {name} failed with exit code {rc}")
    if comm.rank == 0:
        atomic_write_bytes(folder / "study_args.json", json.dumps(argv).encode())
    comm.Barrier()
    return read_json(folder / "summary.json", comm)


def parse_parts(text: str | None, known: tuple[str, ...]) -> list[str] | None:
    """``--parts P[,P...]`` as a list (None: all), each checked against ``known``.

    Raises:
        ConfigError: An unknown or no part.
    """
    if not text:
        return None
    parts = [p for p in text.split(",") if p]
    if not parts or any(p not in known for p in parts):
        raise ConfigError(f"parts = {text!r}: each must be one of {', '.join(known)}")
    return parts


def run_study_command(
    args: argparse.Namespace,
    name: str,
    known: tuple[str, ...],
    run: Callable[..., dict[str, Any]],
    before: Callable[[bool, list[str] | None], Any] | None = None,
    **options: Any,
) -> dict[str, Any] | int:
    """The front shared by ``python -m fsi_dlm study particle|suspension|viscoelastic``.

    Parses ``--parts`` against ``known``, calls ``before(quick, parts)`` (a check that
    must fail before any logging is set up), sets up logging and runs ``run(outdir,
    comm, quick=..., parts=..., figures_dir=..., **options)`` with ``--output``
    (default ``results/studies/<name>``).

    Returns:
        The study's record, or 128 + the signal number when interrupted (rerun the same
        command to continue).
    """
    comm = MPI.COMM_WORLD
    parts = parse_parts(getattr(args, "parts", None), known)
    outdir = getattr(args, "output", None) or Path(f"results/studies/{name}")
    if before is not None:
        before(args.quick, parts)
    setup_logging(args.quiet, args.verbose, comm)
    try:
        return run(
            outdir,
            comm,
            quick=args.quick,
            parts=parts,
            figures_dir=getattr(args, "figures", None),
            **options,
        )
    except Interrupted as e:
        logger.warning("interrupted by %s: rerun the same command to continue", e)
        return 128 + e.signum


def failed_status(record: dict[str, Any], name: str) -> int:
    """0 when every case of the study ran to its end, else 3 (the failed cases logged)."""
    failed = [r["id"] for r in record["cases"] if r["status"] != "done"]
    if failed:
        logger.error("study %s: failed: %s", name, ", ".join(failed))
        return 3
    return 0
