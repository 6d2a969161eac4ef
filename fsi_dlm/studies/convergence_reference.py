# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The body-fitted solution the ``convergence`` study compares with.

:func:`load_reference` computes the left-side profile of the linearised
problem with the project's body-fitted solver
(:mod:`fsi_dlm.reference.channel_bar`) once and caches it in
``DIR/reference/summary.json`` (reused when its parameters and grid match),
or takes the shipped ``fsi_dlm/reference/data/bodyfitted_base.json`` for the base
case. :func:`check_grid` refuses a grid the bar's edges do not lie on.
"""

import logging
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.io.files import read_json
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.reference.channel_bar import PARAMETER_OPTIONS as REFERENCE_FIELDS
from fsi_dlm.reference.channel_bar import aligned_cells, solve_reference, write_summary

__all__ = ["check_grid", "load_reference"]

logger = logging.getLogger("fsi_dlm")

_REFERENCE_KEYS = tuple(name for name, _ in REFERENCE_FIELDS.values())


def check_grid(params: Parameters, cells_per_unit: int) -> None:
    """Raise :class:`ConfigError` unless the channel and the bar edges lie on grid lines."""
    (x0, _), (x1, y1) = bar_box(params)
    for value, name in (
        (params.length, "length"),
        (params.height, "height"),
        (x0, "bar left edge x_c - w/2"),
        (x1, "bar right edge x_c + w/2"),
        (y1, "bar_height"),
    ):
        aligned_cells(value, cells_per_unit, name)


def _is_base_case(params: Parameters) -> bool:
    base = Parameters()
    return all(getattr(params, k) == getattr(base, k) for k in _REFERENCE_KEYS)


def load_reference(
    params: Parameters,
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    cells_per_unit: int | None = 160,
) -> dict[str, Any]:
    """The body-fitted left-side profile the pairs are compared with.

    Args:
        params: Validated parameters (``dp``, ``E``, ``eta`` and the geometry count).
        outdir: Results folder; the solution is cached in ``outdir/reference/``.
        comm: Communicator.
        cells_per_unit: Grid of the project's body-fitted solver; ``None``
            takes the shipped profile (base-case parameters only).

    Returns:
        ``{"source", "cells_per_unit", "y", "du", "top_left_du", "reused"}``.

    Raises:
        ConfigError: For the shipped profile with other than base-case
            parameters, or a grid the bar is not aligned with.

    Note:
        Collective.
    """
    if cells_per_unit is None:
        if not _is_base_case(params):
            raise ConfigError(
                "reference-json: the shipped body-fitted profile is for the base case "
                f"({', '.join(f'{k} = {getattr(Parameters(), k)}' for k in _REFERENCE_KEYS)}); "
                "use --reference-cells for other parameters"
            )
        ref = bodyfitted_base()
        return {
            "source": "shipped fsi_dlm/reference/data/bodyfitted_base.json",
            "cells_per_unit": int(ref["grid_cells_per_unit_length"]),
            "y": list(ref["y"]),
            "du": list(ref["du"]),
            "top_left_du": float(ref["du"][-1]),
            "reused": True,
        }
    folder = Path(outdir) / "reference"
    wanted = {k: getattr(params, k) for k in _REFERENCE_KEYS}
    summary = read_json(folder / "summary.json", comm)
    reused = (
        summary is not None
        and {k: summary.get("parameters", {}).get(k) for k in _REFERENCE_KEYS} == wanted
        and summary.get("discretisation", {}).get("cells_per_unit") == cells_per_unit
    )
    if not reused:
        logger.info("body-fitted reference: %d cells per unit length", cells_per_unit)
        t0 = time.perf_counter()
        result = solve_reference(params, cells_per_unit, comm)
        if comm.rank == 0:
            folder.mkdir(parents=True, exist_ok=True)
        comm.Barrier()
        summary = write_summary(folder, params, result, comm)
        logger.info(
            "body-fitted reference: top-left |u| = %.6e, %d unknowns, %.1f s",
            summary["top_left"]["du"],
            summary["dofs"]["total"],
            time.perf_counter() - t0,
        )
    side = summary["left_side"]
    return {
        "source": f"fsi_dlm.reference.channel_bar, {cells_per_unit} cells per unit length "
        "(Taylor-Hood)",
        "cells_per_unit": int(cells_per_unit),
        "y": list(side["y"]),
        "du": list(side["du"]),
        "top_left_du": float(side["du"][-1]),
        "reused": bool(reused),
    }
