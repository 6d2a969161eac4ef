# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The files of the ``convergence`` study: its table, CSV, JSON and figure.

``convergence.json`` (the record), ``convergence.csv`` (a row per pair,
:data:`CSV_COLUMNS`), ``convergence.md`` (:func:`markdown_table`, also
printed) and ``convergence.png`` (errors against ``h_f``, log-log, with the
fitted slopes), each written atomically on rank 0 by :func:`write_outputs`.
"""

import io
import math
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from fsi_dlm.io.files import atomic_write_bytes, atomic_write_json, atomic_write_text, csv_bytes
from fsi_dlm.studies.convergence_errors import METRICS

__all__ = ["CSV_COLUMNS", "markdown_table", "write_outputs"]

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


def write_outputs(record: dict[str, Any], outdir: Path, comm: MPI.Comm, draw: bool) -> None:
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
