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
computed once and cached, or the shipped ``fsi_dlm/data/bodyfitted_base.json``
for the base case).

Errors of ``|u|`` along the side, for each pair (``r`` is the body-fitted
``|u|`` interpolated linearly, ``np.interp``, at the DLM node heights ``y_i``;
the body-fitted grid is the finer one):

- ``top_left``: signed relative error ``(|u| - r) / r`` at the top-left
  corner ``(x_c - w/2, h_b)``;
- ``max``: the largest ``|(|u| - r)| / r`` over the nodes where
  ``r >= 5 %`` of the body-fitted top-left value (:data:`SIGNIFICANT`):
  near the pinned base ``|u|`` vanishes and a relative error means nothing;
- ``l2``: ``sqrt(int (|u| - r)^2 dy / int r^2 dy)`` over the whole side,
  the trapezoid rule on the DLM nodes.

Observed rates: the least-squares slope of ``log |error|`` against
``log h_f`` (``h_f`` the fluid cell size) over all pairs and over the finer
half of them, and the pairwise rates ``log(e_{k-1} / e_k) / log(h_{k-1} / h_k)``.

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
import io
import logging
import math
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.meshes import parse_mesh
from fsi_dlm.io.files import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_bytes,
    read_json,
)
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.reference.channel_bar import PARAMETER_OPTIONS as REFERENCE_FIELDS
from fsi_dlm.reference.channel_bar import aligned_cells, solve_reference, write_summary
from fsi_dlm.simulation.case import Interrupted, run_case, setup_logging
from fsi_dlm.spec.problem import SETS

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_MESHES",
    "SIGNIFICANT",
    "add_arguments",
    "convergence_rates",
    "load_reference",
    "main",
    "markdown_table",
    "pair_id",
    "parse_pairs",
    "profile_errors",
    "run_convergence",
]

logger = logging.getLogger("fsi_dlm")

#: The paper's mesh pairs at the fixed ratio (section 5.1), then finer ones.
DEFAULT_MESHES = (
    "20x20/2x10,30x30/3x15,40x40/4x20,50x50/5x25,60x60/6x30,"
    "80x80/8x40,100x100/10x50,120x120/12x60,160x160/16x80,200x200/20x100"
)

#: The maximum relative error is taken where the reference ``|u|`` is at
#: least this fraction of its top-left value.
SIGNIFICANT = 0.05

#: Errors reported for each pair (keys of :func:`profile_errors`), with labels.
METRICS: dict[str, str] = {
    "top_left": "top-left",
    "max": f"max (r >= {SIGNIFICANT:.0%} of top)",
    "l2": "relative L2",
}

#: Columns of ``convergence.csv``.
CSV_COLUMNS = (
    "pair",
    "fluid",
    "solid",
    "h_f",
    "h_s",
    "status",
    "steps",
    "dofs",
    "top_left_du",
    "reference_top_left_du",
    "top_left_error",
    "max_error",
    "max_error_y",
    "l2_error",
    "points",
    "rate_top_left",
    "rate_max",
    "rate_l2",
    "wall_s",
    "reused",
    "reason",
)

_REFERENCE_KEYS = tuple(name for name, _ in REFERENCE_FIELDS.values())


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


# -- errors and rates -------------------------------------------------------------------------
def profile_errors(
    side: dict[str, list[float]],
    reference: dict[str, list[float]],
    significant: float = SIGNIFICANT,
) -> dict[str, float]:
    """Errors of a DLM left-side profile of ``|u|`` against the body-fitted one.

    Args:
        side: DLM profile with lists ``y`` and ``du`` (sorted by ``y``).
        reference: Body-fitted profile with lists ``y`` and ``du``.
        significant: The maximum is taken over the nodes where the
            reference is at least this fraction of its top value.

    Returns:
        ``top_left`` (signed relative error at the top node), ``max``
        (largest absolute relative error over the significant nodes),
        ``max_y`` (where), ``l2`` (relative L2 error, trapezoid rule on the
        DLM nodes), ``points`` (significant nodes), ``top_left_du`` and
        ``reference_top_left_du``.
    """
    y = np.asarray(side["y"], dtype=float)
    du = np.asarray(side["du"], dtype=float)
    ry = np.asarray(reference["y"], dtype=float)
    rdu = np.asarray(reference["du"], dtype=float)
    if y.size < 2 or ry.size < 2:
        raise ValueError("a profile needs at least two nodes")
    r = np.interp(y, ry, rdu)
    top = float(rdu[-1])
    keep = r >= significant * top
    rel = np.abs(du[keep] - r[keep]) / r[keep]
    k = int(np.argmax(rel)) if rel.size else 0
    l2 = math.sqrt(np.trapezoid((du - r) ** 2, y) / np.trapezoid(r**2, y))
    return {
        "top_left": float((du[-1] - r[-1]) / r[-1]),
        "max": float(rel[k]) if rel.size else 0.0,
        "max_y": float(y[keep][k]) if rel.size else float("nan"),
        "l2": float(l2),
        "points": int(np.count_nonzero(keep)),
        "top_left_du": float(du[-1]),
        "reference_top_left_du": float(r[-1]),
    }


def convergence_rates(h: npt.ArrayLike, error: npt.ArrayLike) -> dict[str, Any]:
    """Observed rates of ``|error|`` against the mesh size ``h``.

    Args:
        h: Mesh sizes, decreasing.
        error: Errors (their absolute values are used).

    Returns:
        ``fit`` (least-squares slope of ``log |e|`` against ``log h`` over all
        points), ``fit_fine`` (the same over the finer half, at least three
        points; ``None`` with fewer than four points), ``pairwise`` (one rate
        per consecutive pair, ``None`` where an error is zero) and
        ``monotone`` (every refinement reduced ``|e|``).
    """
    h = np.asarray(h, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))

    def slope(hh: npt.NDArray, ee: npt.NDArray) -> float | None:
        ok = ee > 0
        if np.count_nonzero(ok) < 2:
            return None
        return float(np.polyfit(np.log(hh[ok]), np.log(ee[ok]), 1)[0])

    pairwise: list[float | None] = []
    for k in range(1, h.size):
        if e[k] > 0 and e[k - 1] > 0 and h[k] != h[k - 1]:
            pairwise.append(float(math.log(e[k - 1] / e[k]) / math.log(h[k - 1] / h[k])))
        else:
            pairwise.append(None)
    n_fine = max(3, (h.size + 1) // 2)
    return {
        "fit": slope(h, e),
        "fit_fine": slope(h[-n_fine:], e[-n_fine:]) if h.size >= 4 else None,
        "fine_points": int(min(n_fine, h.size)),
        "pairwise": pairwise,
        "monotone": bool(np.all(np.diff(e) < 0)),
    }


# -- the reference ----------------------------------------------------------------------------
def _check_grid(params: Parameters, cells_per_unit: int) -> None:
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
            "source": "shipped fsi_dlm/data/bodyfitted_base.json",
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
        "source": f"fsi_dlm.reference.channel_bar, {cells_per_unit} cells per unit length (Taylor-Hood)",
        "cells_per_unit": int(cells_per_unit),
        "y": list(side["y"]),
        "du": list(side["du"]),
        "top_left_du": float(side["du"][-1]),
        "reused": bool(reused),
    }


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
    rows: list[dict[str, Any]] = []
    for p in cases:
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
        rows.append(row)
    rates = _rates(rows)
    record = {
        "kind": "DLM/FD against the body-fitted solution under mesh refinement",
        "parameters": {k: v for k, v in base.to_dict().items() if k not in ("fluid", "solid")},
        "reference": {k: v for k, v in ref.items() if k not in ("y", "du")},
        "rules": {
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
        },
        "pairs": rows,
        "rates": rates,
        "mpi_size": comm.size,
        "wall_s": time.perf_counter() - t_start,
        "version": __version__,
    }
    _write_outputs(record, outdir, comm, draw)
    return record


def _rates(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Rates per metric over the converged pairs; pairwise rates also go into the rows."""
    ok = [r for r in rows if "l2_error" in r]
    out: dict[str, Any] = {}
    for key in METRICS:
        col = "top_left_error" if key == "top_left" else f"{key}_error"
        if len(ok) < 2:
            out[key] = None
            continue
        rate = convergence_rates([r["h_f"] for r in ok], [r[col] for r in ok])
        out[key] = rate
        for r, pw in zip(ok, [None, *rate["pairwise"]], strict=True):
            r[f"rate_{key}"] = pw
    return out


# -- outputs ----------------------------------------------------------------------------------
def _pct(v: Any, signed: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{100 * v:+.2f} %" if signed else f"{100 * v:.2f} %"


def _num(v: Any, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


def markdown_table(record: dict[str, Any]) -> str:
    """The errors of every pair and the fitted rates as a Markdown table."""
    lines = [
        "| fluid / solid | h_f | top-left u (DLM) | top-left error | max error (at y) "
        "| L2 error | rate L2 | time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in record["pairs"]:
        if "l2_error" not in r:
            lines.append(
                f"| F({r['fluid']})/S({r['solid']}) | {r['h_f']:.4f} | {r['status']} "
                f"| - | - | - | - | {r['wall_s']:.1f} s |"
            )
            continue
        lines.append(
            f"| F({r['fluid']})/S({r['solid']}) | {r['h_f']:.4f} | {r['top_left_du']:.4e} "
            f"| {_pct(r['top_left_error'], True)} "
            f"| {_pct(r['max_error'])} ({r['max_error_y']:.3f}) "
            f"| {_pct(r['l2_error'])} | {_num(r.get('rate_l2'))} | {r['wall_s']:.1f} s |"
        )
    rates = record["rates"]
    lines.append("")
    lines.append("| error | fitted rate (all) | fitted rate (finer half) | monotone |")
    lines.append("|---|---|---|---|")
    for key, label in METRICS.items():
        rate = rates.get(key)
        if rate is None:
            lines.append(f"| {label} | - | - | - |")
            continue
        lines.append(
            f"| {label} | {_num(rate['fit'])} | {_num(rate['fit_fine'])} "
            f"| {'yes' if rate['monotone'] else 'no'} |"
        )
    ref = record["reference"]
    lines.append("")
    lines.append(
        f"Reference: {ref['source']}, top-left |u| = {ref['top_left_du']:.6e}. "
        f"Set {record['parameters']['set']}, "
        f"{'steady' if record['parameters']['steady'] else 'pseudo-time'}, "
        f"geometry update {'on' if record['parameters']['geometry_update'] else 'off'}; "
        f"{record['mpi_size']} process(es); the pairs' own run times add up to "
        f"{sum(r['wall_s'] for r in record['pairs']):.1f} s, this invocation took "
        f"{record['wall_s']:.1f} s."
    )
    return "\n".join(lines) + "\n"


def _figure(record: dict[str, Any]) -> bytes:
    """Errors against ``h_f`` on log-log axes, with the least-squares lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in record["pairs"] if "l2_error" in r]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if not ok:
        ax.text(0.5, 0.5, "no converged pair", ha="center", transform=ax.transAxes)
    h = np.array([r["h_f"] for r in ok])
    for (key, label), marker in zip(METRICS.items(), "osd", strict=True):
        col = "top_left_error" if key == "top_left" else f"{key}_error"
        e = np.abs([r[col] for r in ok])
        rate = record["rates"].get(key) or {}
        fit = rate.get("fit")
        text = label if fit is None else f"{label}: slope {fit:.2f}"
        if rate.get("fit_fine") is not None:
            text += f" (finer half {rate['fit_fine']:.2f})"
        (line,) = ax.loglog(h, e, marker=marker, linestyle="-", label=text)
        good = e > 0
        if fit is not None and np.count_nonzero(good) >= 2:
            c = np.polyfit(np.log(h[good]), np.log(e[good]), 1)
            hh = np.array([h.min(), h.max()])
            ax.loglog(hh, np.exp(np.polyval(c, np.log(hh))), ":", color=line.get_color())
    ax.set_xlabel("fluid cell size h_f")
    ax.set_ylabel("relative error of |u| on the left side")
    p = record["parameters"]
    ax.set_title(
        f"DLM/FD vs body-fitted, {p['set']}, "
        f"{'steady' if p['steady'] else 'pseudo-time'}, "
        f"geometry update {'on' if p['geometry_update'] else 'off'}",
        fontsize=10,
    )
    ax.grid(True, which="both", alpha=0.3)
    if ok:
        ax.legend(fontsize=8)
    labels = [f"F{r['fluid']}\nS{r['solid']}" for r in ok]
    for hx, lab in zip(h, labels, strict=True):
        ax.annotate(lab, (hx, ax.get_ylim()[0]), fontsize=6, ha="center", va="bottom")
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _write_outputs(record: dict[str, Any], outdir: Path, comm: MPI.Comm, draw: bool) -> None:
    """``convergence.{json,csv,md,png}``, atomically on rank 0 (collective)."""
    table = markdown_table(record)
    record["files"] = ["convergence.json", "convergence.csv", "convergence.md"]
    if draw:
        record["files"].append("convergence.png")
    if comm.rank == 0:
        atomic_write_bytes(outdir / "convergence.csv", csv_bytes(record["pairs"], CSV_COLUMNS))
        if draw:
            atomic_write_bytes(outdir / "convergence.png", _figure(record))
    comm.Barrier()
    atomic_write_text(outdir / "convergence.md", table, comm)
    atomic_write_json(outdir / "convergence.json", record, comm)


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
        help="compare with the shipped fsi_dlm/data/bodyfitted_base.json (base case only)",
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
        _check_grid(params, cells)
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
