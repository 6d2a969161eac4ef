# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The files of a paper study: its tables (CSV, JSON) and figures, written on rank 0.

``<study>_cases.csv`` holds one row per case (:data:`CASE_COLUMNS`),
``<study>_profiles.csv`` the plotted left-side profiles,
``flow_shear_lines.csv`` (``flow``) the shear rate along each sampling line,
``<study>.json`` the whole record; the figures are drawn by
:mod:`fsi_dlm.studies.paper_figures`. Every file is written atomically.
"""

import json
from pathlib import Path

import numpy as np

from fsi_dlm.io.files import atomic_write_bytes, csv_bytes
from fsi_dlm.studies.paper_cases import STUDIES
from fsi_dlm.studies.paper_figures import (
    flow_figure,
    flow_zoom_figure,
    profile_figure,
    shear_lines_figure,
)

__all__ = ["CASE_COLUMNS", "write_outputs"]

#: Columns of ``<study>_cases.csv``.
CASE_COLUMNS = (
    "case",
    "set",
    "label",
    "fluid",
    "solid",
    "dp",
    "dt",
    "steady",
    "status",
    "steps",
    "top_du",
    "err_top_pct",
    "err_side_pct",
    "wall_s",
    "unknowns",
    "multiplier_points",
    "dependent_constraints",
    "reused",
    "reason",
)


def _profile_rows(record: dict) -> list[dict]:
    """One row per case and node of the left side: the plotted profiles."""
    prof_rows = []
    for r in record["cases"]:
        p = r["profile"]
        for i in range(len(p["y"])):
            prof_rows.append(
                {"case": r["case"], "set": r["set"], "label": r["label"]}
                | {k: p[k][i] for k in ("y", "ux", "uy", "du", "eps11", "eps22")}
            )
    return prof_rows


def _shear_line_rows(record: dict) -> list[dict]:
    """One row per case and sample of the ``flow`` study's lines: shear rate, jump, ``|v|``."""
    line_rows = []
    for r in record["cases"]:
        for line, d in r.get("shear_jump", {}).items():
            res = dict(zip(np.round(d["s_res"], 12), d["residual"], strict=True))
            for s, g, v in zip(d["s"], d["gamma"], d["v_boundary"], strict=True):
                line_rows.append(
                    {"case": r["case"], "set": r["set"], "line": line, "s": s, "gamma": g}
                    | {"residual": res.get(round(s, 12)), "v_boundary": v}
                )
    return line_rows


def _figures(record: dict, outdir: Path) -> dict[str, bytes]:
    """The study's PNGs by file name (the ``flow`` study's from its cases' files in ``outdir``)."""
    import matplotlib

    matplotlib.use("Agg")
    name = record["study"]
    files = {}
    for quantity, fig in STUDIES[name].figures:
        files[f"{name}_{quantity}.png"] = profile_figure(record, quantity, fig)
    if name == "flow":
        files["flow.png"] = flow_figure(record, outdir)
        files["flow_zoom.png"] = flow_zoom_figure(record, outdir)
        files["flow_shear_lines.png"] = shear_lines_figure(record)
    return files


def write_outputs(record: dict, outdir: Path, figures_dir: Path, draw: bool) -> list[str]:
    """Tables (CSV, JSON) and figures of a study, rank 0 only; returns the file names.

    Args:
        record: The study's record (:func:`fsi_dlm.studies.paper_record.study_record`);
            its ``files`` is set to the names written.
        outdir: Study folder (the ``flow`` figures read its cases' fields).
        figures_dir: Where the files go.
        draw: Draw the PNGs.
    """
    name = record["study"]
    files = {}
    files[f"{name}_cases.csv"] = csv_bytes(record["cases"], CASE_COLUMNS)
    files[f"{name}_profiles.csv"] = csv_bytes(
        _profile_rows(record), ("case", "set", "label", "y", "ux", "uy", "du", "eps11", "eps22")
    )
    if name == "flow":
        files["flow_shear_lines.csv"] = csv_bytes(
            _shear_line_rows(record),
            ("case", "set", "line", "s", "gamma", "residual", "v_boundary"),
        )
    if draw:
        files.update(_figures(record, outdir))
    names = [*files, f"{name}.json"]
    record["files"] = names
    for fname, data in files.items():
        atomic_write_bytes(figures_dir / fname, data)
    atomic_write_bytes(figures_dir / f"{name}.json", (json.dumps(record, indent=1) + "\n").encode())
    return names
