# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``convergence`` command: DLM/FD against the body-fitted solution under refinement.

The DLM/FD solver runs on a sequence of (fluid, solid) mesh pairs, by
default the paper's fixed ratio F(20x20)/S(2x10) ... F(60x60)/S(6x30)
(section 5.1) and the finer F(80x80)/S(8x40), F(100x100)/S(10x50),
F(120x120)/S(12x60), F(160x160)/S(16x80), F(200x200)/S(20x100) (all ten
take well under a minute in serial on a 2-core machine, a third of it the
finest pair and a third the 160 cells/unit reference). Each solution's
profile along the bar's left side ``x = x_c - w/2`` is compared with the
body-fitted solution of the same linearised problem (:mod:`fsi_dlm.reference.channel_bar`,
computed once and cached, or the shipped ``fsi_dlm/reference/data/bodyfitted_base.json``
for the base case).

The errors of ``|u|`` along the side (top-left, maximum, relative L2) and
their observed rates under refinement are defined in
:mod:`fsi_dlm.studies.convergence_errors`; the reference in
:mod:`fsi_dlm.studies.convergence_reference`, the files in
:mod:`fsi_dlm.studies.convergence_outputs`.

The defaults are the steady mode and the linearised problem
(``geometry_update = False``, multiplier points at the undeformed bar),
because that is the problem the body-fitted reference solves;
``--pseudo-time`` and ``--geometry-update`` compare the other variants with
the same reference (the difference then includes the geometric
nonlinearity: with the update the top-left error is about 0.25 percentage
point smaller, e.g. -1.60 % instead of -1.88 % at F(100x100)/S(10x50)).

Results folder ``DIR``:

- ``cases/<pair>/``: each pair's :func:`fsi_dlm.simulation.case.run_case` folder; a pair
  whose ``summary.json`` holds the same parameters is read back, not rerun;
- ``reference/summary.json``: the body-fitted solution (reused when its
  parameters and grid match);
- ``convergence.json``, ``convergence.csv``, ``convergence.md`` (the
  Markdown table, also printed) and ``convergence.png`` (errors against
  ``h_f``, log-log, with the fitted slopes). Every file is written
  atomically on rank 0.

Exit codes: 0 when every pair converged, 3 when one did not (its row says
why; the rates use the others), 2 on bad input.
"""

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.meshes import parse_mesh
from fsi_dlm.io.files import read_json
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import Interrupted, run_case, setup_logging
from fsi_dlm.spec.problem import SETS
from fsi_dlm.studies.convergence_errors import SIGNIFICANT, pair_rates, profile_errors
from fsi_dlm.studies.convergence_outputs import markdown_table, write_outputs
from fsi_dlm.studies.convergence_reference import check_grid, load_reference

__all__ = [
    "DEFAULT_MESHES",
    "add_arguments",
    "main",
    "pair_id",
    "parse_pairs",
    "run_convergence",
]

logger = logging.getLogger("fsi_dlm")

#: The paper's mesh pairs at the fixed ratio (section 5.1), then finer ones.
DEFAULT_MESHES = (
    "20x20/2x10,30x30/3x15,40x40/4x20,50x50/5x25,60x60/6x30,"
    "80x80/8x40,100x100/10x50,120x120/12x60,160x160/16x80,200x200/20x100"
)

#: How the record's errors and rates are defined (``convergence.json``'s ``rules``).
_RULES = {
    "top_left": "signed relative error of |u| at (x_c - w/2, h_b)",
    "max": (
        f"largest |relative error| of |u| over the DLM nodes of the left side where "
        f"the reference |u| >= {SIGNIFICANT:g} x its top-left value"
    ),
    "l2": (
        "sqrt(int (|u| - r)^2 dy / int r^2 dy) over the left side, trapezoid rule "
        "on the DLM nodes, r = body-fitted |u| interpolated linearly (np.interp)"
    ),
    "rates": (
        "fit: least-squares slope of log|error| vs log h_f over all converged pairs; "
        "fit_fine: the same over the finer half (at least 3 pairs); pairwise: "
        "log(e_prev/e)/log(h_prev/h)"
    ),
}


# -- input ------------------------------------------------------------------------------------
def parse_pairs(text: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Parse ``"20x20/2x10,30x30/3x15"`` into ``[((20, 20), (2, 10)), ...]``.

    Args:
        text: Comma-separated ``FLUID/SOLID`` mesh pairs, each mesh ``NXxNY``.

    Returns:
        The pairs, sorted from the coarsest to the finest fluid mesh.

    Raises:
        ConfigError: On a malformed pair, a repeated pair, or fewer than two pairs.
    """
    pairs = []
    for item in (s.strip() for s in str(text).split(",")):
        if not item:
            continue
        parts = item.split("/")
        if len(parts) != 2:
            raise ConfigError(f"meshes: {item!r} is not a pair FLUID/SOLID such as '20x20/2x10'")
        pairs.append(
            (parse_mesh(parts[0], "meshes (fluid)"), parse_mesh(parts[1], "meshes (solid)"))
        )
    if len(pairs) < 2:
        raise ConfigError(f"meshes = {text!r}: a convergence study needs at least two pairs")
    if len(set(pairs)) != len(pairs):
        raise ConfigError(f"meshes = {text!r}: a pair is repeated")
    return sorted(pairs, key=lambda fs: (fs[0][0] * fs[0][1], fs[1][0] * fs[1][1]))


def pair_id(fluid: tuple[int, int], solid: tuple[int, int]) -> str:
    """Folder name of a pair, e.g. ``F20x20_S2x10``."""
    return f"F{fluid[0]}x{fluid[1]}_S{solid[0]}x{solid[1]}"


# -- running ----------------------------------------------------------------------------------
def _run_pair(params: Parameters, folder: Path, comm: MPI.Comm) -> tuple[dict[str, Any], bool]:
    """A pair's summary: read back if ``folder`` holds the same case, else run now."""
    summary = read_json(folder / "summary.json", comm)
    if summary is not None and summary.get("parameters") == params.to_dict():
        return summary, True
    summary = run_case(params, folder, comm, checkpoint_every=0, write_fields=False)
    return summary, False


def _mesh_sizes(p: Parameters) -> tuple[float, float]:
    h_f = max(p.length / p.fluid[0], p.height / p.fluid[1])
    h_s = max(p.bar_width / p.solid[0], p.bar_height / p.solid[1])
    return h_f, h_s


def _pair_row(p: Parameters, outdir: Path, comm: MPI.Comm, ref: dict[str, Any]) -> dict[str, Any]:
    """Run (or read back) one pair and compare it with the reference: its row, logged."""
    pid = pair_id(p.fluid, p.solid)
    t0 = time.perf_counter()
    summary, reused = _run_pair(p, outdir / "cases" / pid, comm)
    wall = (
        float(summary.get("timings", {}).get("total_s", float("nan")))
        if reused
        else time.perf_counter() - t0
    )
    h_f, h_s = _mesh_sizes(p)
    row: dict[str, Any] = {
        "pair": pid,
        "fluid": f"{p.fluid[0]}x{p.fluid[1]}",
        "solid": f"{p.solid[0]}x{p.solid[1]}",
        "h_f": h_f,
        "h_s": h_s,
        "status": "converged" if summary.get("converged") else "not converged",
        "reason": summary.get("reason"),
        "steps": int(summary.get("steps", 0)),
        "dofs": int(summary.get("dofs", {}).get("total", 0)),
        "wall_s": wall,
        "reused": reused,
    }
    if summary.get("converged") and len(summary.get("left_side", {}).get("y", [])) >= 2:
        err = profile_errors(summary["left_side"], ref)
        row |= {
            "top_left_du": err["top_left_du"],
            "reference_top_left_du": err["reference_top_left_du"],
            "top_left_error": err["top_left"],
            "max_error": err["max"],
            "max_error_y": err["max_y"],
            "l2_error": err["l2"],
            "points": err["points"],
        }
        logger.info(
            "%-18s h_f %.4f: top-left %+.2f %%, max %.2f %% (y = %.3f), L2 %.2f %%; %s%.1f s",
            pid,
            h_f,
            100 * err["top_left"],
            100 * err["max"],
            err["max_y"],
            100 * err["l2"],
            "cached, " if reused else "",
            wall,
        )
    else:
        logger.error("%-18s not converged: %s", pid, summary.get("reason"))
    return row


def run_convergence(
    base: Parameters,
    pairs: list[tuple[tuple[int, int], tuple[int, int]]],
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    reference_cells: int | None = 160,
    draw: bool = True,
) -> dict[str, Any]:
    """Run (or read back) every pair, compare with the body-fitted profile, write the outputs.

    Args:
        base: Validated parameters; ``fluid`` and ``solid`` are replaced by each pair's.
        pairs: ``(fluid, solid)`` mesh pairs, coarsest first.
        outdir: Results folder (created).
        comm: Communicator.
        reference_cells: Grid of the body-fitted solver, or ``None`` for the
            shipped profile (base case only).
        draw: Also write ``convergence.png``.

    Returns:
        The record written to ``convergence.json``.

    Note:
        Collective.
    """
    outdir = Path(outdir)
    t_start = time.perf_counter()
    cases = []
    for fluid, solid in pairs:
        p = Parameters.from_dict(base.to_dict() | {"fluid": fluid, "solid": solid})
        cases.append(p)  # validates every pair before any work
    if comm.rank == 0:
        (outdir / "cases").mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    ref = load_reference(base, outdir, comm, reference_cells)
    rows = [_pair_row(p, outdir, comm, ref) for p in cases]
    rates = pair_rates(rows)
    record = {
        "kind": "DLM/FD against the body-fitted solution under mesh refinement",
        "parameters": {k: v for k, v in base.to_dict().items() if k not in ("fluid", "solid")},
        "reference": {k: v for k, v in ref.items() if k not in ("y", "du")},
        "rules": dict(_RULES),
        "pairs": rows,
        "rates": rates,
        "mpi_size": comm.size,
        "wall_s": time.perf_counter() - t_start,
        "version": __version__,
    }
    write_outputs(record, outdir, comm, draw)
    return record


# -- command line -----------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m fsi_dlm convergence``."""
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("results/convergence"),
        help="results folder; pairs go to OUTPUT/cases/<pair>/ and are reused on a rerun",
    )
    parser.add_argument(
        "--meshes",
        default=DEFAULT_MESHES,
        metavar="F/S,...",
        help="comma-separated fluid/solid mesh pairs NXxNY/MXxMY",
    )
    parser.add_argument(
        "--set", dest="set", default="D_V", help="set of Table 1: " + ", ".join(SETS)
    )
    ref = parser.add_mutually_exclusive_group()
    ref.add_argument(
        "--reference-cells",
        default="160",
        metavar="N",
        help="cells per unit length of the project's body-fitted solver (computed once, "
        "cached in OUTPUT/reference/); the bar edges must lie on its grid lines",
    )
    ref.add_argument(
        "--reference-json",
        action="store_true",
        help="compare with the shipped fsi_dlm/reference/data/bodyfitted_base.json"
        " (base case only)",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--steady",
        dest="steady",
        action="store_const",
        const=True,
        default=True,
        help="solve each pair's fixed point directly (default)",
    )
    mode.add_argument(
        "--pseudo-time",
        dest="steady",
        action="store_const",
        const=False,
        help="pseudo-time stepping (eq. 9) to the same fixed point",
    )
    geo = parser.add_mutually_exclusive_group()
    geo.add_argument(
        "--geometry-update",
        dest="geometry_update",
        action="store_const",
        const=True,
        default=False,
        help="move the multiplier points with the solid, as the paper does "
        "(default off: the linearised problem the body-fitted reference solves)",
    )
    geo.add_argument(
        "--no-geometry-update",
        dest="geometry_update",
        action="store_const",
        const=False,
        help="keep the multiplier points at the undeformed bar (default)",
    )
    parser.add_argument("--dt", default=None, help="pseudo-time step (with --pseudo-time)")
    parser.add_argument("--tol", default=None, help="convergence tolerance on t_c (eq. 30)")
    parser.add_argument("--max-steps", dest="max_steps", default=None, help="steps allowed")
    parser.add_argument("--no-figure", action="store_true", help="skip convergence.png")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    verbosity.add_argument("--verbose", action="store_true", help="log debug messages too")


def _parameters(args: argparse.Namespace) -> Parameters:
    values: dict[str, Any] = {
        "set": args.set,
        "steady": bool(args.steady),
        "geometry_update": bool(args.geometry_update),
    }
    for name in ("dt", "tol", "max_steps"):
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    return Parameters.from_dict(values, source="command line")


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm convergence``; returns the exit code."""
    comm = MPI.COMM_WORLD
    params = _parameters(args)
    pairs = parse_pairs(args.meshes)
    for fluid, solid in pairs:
        Parameters.from_dict(params.to_dict() | {"fluid": fluid, "solid": solid})
    cells: int | None = None
    if not args.reference_json:
        text = str(args.reference_cells)
        if not text.strip().isdigit() or int(text) < 1:
            raise ConfigError(f"reference-cells = {text!r}: must be a positive integer")
        cells = int(text)
        check_grid(params, cells)
    outdir = args.output
    problem = None
    if comm.rank == 0 and outdir.exists() and not outdir.is_dir():
        problem = f"output = {str(outdir)!r}: exists and is not a folder"
    problem = comm.bcast(problem, root=0)
    if problem:
        raise ConfigError(problem)
    setup_logging(args.quiet, args.verbose, comm)
    logger.info(
        "convergence: %d pairs, set %s, %s, geometry update %s, %d process(es)",
        len(pairs),
        params.set,
        "steady" if params.steady else "pseudo-time",
        "on" if params.geometry_update else "off",
        comm.size,
    )
    try:
        record = run_convergence(
            params, pairs, outdir, comm, reference_cells=cells, draw=not args.no_figure
        )
    except Interrupted as e:
        logger.warning(
            "interrupted by %s: finished pairs are kept in %s; rerun the same command to continue",
            e,
            outdir / "cases",
        )
        return 128 + e.signum
    if comm.rank == 0:
        print(markdown_table(record), end="", flush=True)
    failed = [r["pair"] for r in record["pairs"] if r["status"] != "converged"]
    if failed:
        logger.error("not converged: %s", ", ".join(failed))
        return 3
    logger.info("%.1f s; results in %s", record["wall_s"], outdir / "convergence.json")
    return 0
