# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The record of a paper study: one row per case and the conclusions drawn from them.

:func:`study_record` turns the cases' summaries into the study's record (also
``<study>.json``): per case its status, top-left ``|u|`` and error against the
body-fitted reference (:func:`reference_profile`), its profiles along the
bar's left side; then the conclusions: spread between the sets, refused
cases, and for the ``dt`` study the spread over dt, for ``flow`` the
shear-rate jump and the leakage of B against D.
"""

import re
from typing import Any

import numpy as np

from fsi_dlm import __version__
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.studies.paper_cases import Case, Study

__all__ = ["TOO_DENSE", "reference_profile", "study_record"]

#: Status of a case whose collocation the solver refused.
TOO_DENSE = "collocation too dense"


def _status(summary: dict[str, Any]) -> str:
    if summary.get("converged"):
        return "converged"
    if str(summary.get("reason", "")).startswith(TOO_DENSE):
        return TOO_DENSE
    return "not converged"


def reference_profile(dp: float) -> dict[str, Any]:
    """The body-fitted ``|u|`` along the left side (dp = 1), scaled by ``dp``."""
    ref = bodyfitted_base()
    return {"y": ref["y"], "du": [dp * v for v in ref["du"]], "scale": dp}


def _errors(profile: dict[str, list[float]], ref: dict[str, Any]) -> tuple[float, float]:
    """Top-left error and worst error along the side, % of the reference top value."""
    y, du = np.asarray(profile["y"]), np.asarray(profile["du"])
    r = np.interp(y, ref["y"], ref["du"])
    top = ref["du"][-1]
    return 100 * (du[-1] / top - 1), 100 * float(np.max(np.abs(du - r))) / top


def _dependent(reason: str) -> str | None:
    """``"800 of 2400"`` from a collocation refusal's reason (None otherwise)."""
    m = re.search(r"(\d+) of the (\d+) multiplier constraints", reason)
    return f"{m.group(1)} of {m.group(2)}" if m else None


def _spread(values: list[float]) -> float:
    v = np.asarray(values)
    return float(100 * (v.max() - v.min()) / abs(v.mean()))


def _case_row(case: Case, summary: dict[str, Any], reused: bool) -> dict[str, Any]:
    """One row of the record: what a case ran and what it gave."""
    p = case.params
    status = _status(summary)
    prof = summary.get("left_side", {})
    top = summary.get("top_left", {})
    err_top = err_side = None
    if status != TOO_DENSE and prof.get("y"):
        err_top, err_side = _errors(prof, reference_profile(p.dp))
    return {
        "case": case.id,
        "set": p.set,
        "label": case.label,
        "group": case.group,
        "fluid": f"{p.fluid[0]}x{p.fluid[1]}",
        "solid": f"{p.solid[0]}x{p.solid[1]}",
        "dp": p.dp,
        "dt": p.dt,
        "steady": p.steady,
        "status": status,
        "converged": bool(summary["converged"]),
        "reason": summary.get("reason", ""),
        "steps": int(summary["steps"]),
        "top_du": top.get("du"),
        "top_ux": top.get("ux"),
        "top_uy": top.get("uy"),
        "err_top_pct": err_top,
        "err_side_pct": err_side,
        "wall_s": float(summary["timings"].get("total_s", 0.0)),
        "reused": reused,
        "unknowns": summary.get("dofs", {}).get("total"),
        "multiplier_points": summary.get("dofs", {}).get("multiplier_points"),
        "dependent_constraints": _dependent(summary.get("reason", "")),
        "profile": {k: prof.get(k, []) for k in ("y", "ux", "uy", "du", "eps11", "eps22")},
    }


def study_record(
    study: Study,
    cases: list[Case],
    results: list[tuple[Case, dict[str, Any], bool, dict[str, Any]]],
    steady: bool,
    mpi_size: int,
) -> dict[str, Any]:
    """The study's record: its rows, the reference and the conclusions.

    Args:
        study: The study.
        cases: Its cases (the first one's ``dp`` scales the reference).
        results: ``(case, summary, reused, extra)`` per case, ``extra`` added to its row.
        steady: Steady mode.
        mpi_size: Processes that ran the cases.
    """
    dp = cases[0].params.dp
    ref = reference_profile(dp)
    rows = []
    for case, summary, reused, extra in results:
        row = _case_row(case, summary, reused)
        row.update(extra)
        rows.append(row)
    record = {
        "study": study.name,
        "title": _title(study, rows),
        "paper_figures": [f for _, f in study.figures] or ["Fig. 9"],
        "fsi_dlm": __version__,
        "mpi_size": mpi_size,
        "steady": steady,
        "sets": list(dict.fromkeys(r["set"] for r in rows)),
        "reference": {
            "source": "fsi_dlm.reference.base_profile.bodyfitted_base() (dp = 1), "
            + (f"scaled by dp = {dp:g} (the problem is linear to ~2 %)" if dp != 1 else "as is"),
            "top_du": ref["du"][-1],
        },
        "cases": rows,
    }
    record["conclusions"] = _conclusions(study, rows)
    return record


def _title(study: Study, rows: list[dict]) -> str:
    """The study's title with the parameters common to all its cases."""
    parts = []
    for key, fmt in (
        ("fluid", "F({})"),
        ("solid", "S({})"),
        ("dp", "dp = {:g}"),
        ("dt", "dt = {:g}"),
    ):
        values = {r[key] for r in rows}
        if len(values) == 1 and not (key == "dt" and rows[0]["steady"]):
            parts.append(fmt.format(values.pop()))
    if parts[:2] and parts[0].startswith("F") and parts[1].startswith("S"):
        parts[:2] = [f"{parts[0]}/{parts[1]}"]
    return ", ".join([study.title, *parts])


def _by_group(rows):
    groups: dict[int, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    return [groups[k] for k in sorted(groups)]


def _conclusions(study: Study, rows: list[dict]) -> dict[str, Any]:
    """Per config: the sets' top-left ``|u|`` and errors, and their spread; refused cases."""
    c: dict[str, Any] = {}
    spreads = []
    for g in _by_group(rows):
        ok = [r for r in g if r["converged"]]
        entry = {
            "label": g[0]["label"],
            "top_du": {r["set"]: r["top_du"] for r in ok},
            "err_top_pct": {r["set"]: r["err_top_pct"] for r in ok},
            "err_side_pct": {r["set"]: r["err_side_pct"] for r in ok},
            "status": {r["set"]: r["status"] for r in g},
        }
        if len(ok) >= 2:
            entry["set_spread_pct"] = _spread([r["top_du"] for r in ok])
        spreads.append(entry)
    c["per_config"] = spreads
    values = [e["set_spread_pct"] for e in spreads if "set_spread_pct" in e]
    c["max_set_spread_pct"] = max(values) if values else None
    c["too_dense"] = sorted({r["label"] for r in rows if r["status"] == TOO_DENSE})
    c["not_converged"] = sorted(r["case"] for r in rows if r["status"] == "not converged")
    if study.name == "dt":
        c.update(_dt_conclusions(rows))
    if study.name == "flow":
        c.update(_flow_conclusions(rows))
    return c


def _dt_conclusions(rows: list[dict]) -> dict[str, Any]:
    """The ``dt`` study: per set, the spread over dt of the top-left ``|u|`` and the profile."""
    per_set = {}
    for s in dict.fromkeys(r["set"] for r in rows):
        ok = [r for r in rows if r["set"] == s and r["converged"]]
        if len(ok) >= 2:
            du = np.array([r["profile"]["du"] for r in ok])
            per_set[s] = {
                "top_du": {f"{r['dt']:g}": r["top_du"] for r in ok},
                "steps": {f"{r['dt']:g}": r["steps"] for r in ok},
                "top_spread_pct": _spread([r["top_du"] for r in ok]),
                "profile_spread_pct": float(
                    100 * np.max(du.max(axis=0) - du.min(axis=0)) / np.abs(du).max()
                ),
            }
    return {
        "dt_spread": per_set,
        "max_dt_spread_pct": max((v["top_spread_pct"] for v in per_set.values()), default=None),
    }


def _flow_conclusions(rows: list[dict]) -> dict[str, Any]:
    """The ``flow`` study: the shear-rate jump and the leakage per set, and B over D."""
    c: dict[str, Any] = {}
    jumps = {r["set"]: r["shear_jump"] for r in rows if "shear_jump" in r}
    summary = {
        s: {line: {k: v[k] for k in ("mean", "rms_pct", "range_pct")} for line, v in j.items()}
        for s, j in jumps.items()
    }
    ratios = {}
    for b, d in (("B_V", "D_V"), ("B_SV", "D_SV")):
        if b in jumps and d in jumps:
            ratios[f"{b}/{d}"] = {
                line: {
                    "rms": jumps[b][line]["rms"] / jumps[d][line]["rms"],
                    "range": jumps[b][line]["range"] / jumps[d][line]["range"],
                }
                for line in jumps[b]
            }
    c["shear_jump"] = summary
    c["shear_jump_ratio_B_over_D"] = ratios
    leaks = {r["set"]: r["leak"] for r in rows if "leak" in r}
    c["leak"] = leaks
    c["leak_ratio_B_over_D"] = {
        f"{b}/{d}": {k: leaks[b][k] / leaks[d][k] for k in ("boundary_rms", "flux_fraction")}
        for b, d in (("B_V", "D_V"), ("B_SV", "D_SV"))
        if b in leaks and d in leaks
    }
    return c
