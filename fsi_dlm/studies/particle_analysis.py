# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The numbers of ``study particle`` (:mod:`fsi_dlm.studies.particle`) from its runs.

:func:`analyse` turns the runs' ``summary.json`` particle histories and the body-fitted
references' summaries into the study's record: the stiff disk's mean rotation rate
against the torque-free one (error, observed rate), the ellipse's period (the time its
unwrapped angle takes to fall by ``2 pi``, and twice the time to fall by ``pi``)
against the body-fitted orbit and Jeffery's ``2 pi (r + 1/r) / gamma``, the order in
dt of its angle at a fixed time, the ellipses of other aspect ratios' periods from a
quarter turn, the order in dt of a soft disk's ``D`` early in its transient (from the
differences between halved steps, with Richardson's extrapolation), the soft disks'
``D / Ca`` and angle over the second
half of each run (beside the exact unbounded steady state of
:mod:`fsi_dlm.studies.elastic_disk_theory`), and the elongation's steady ``D`` against the
linearised reference. Serial (rank 0).
"""

import itertools
import math
from typing import Any

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.studies.elastic_disk_theory import steady_state
from fsi_dlm.studies.particle_cases import ELLIPSE, PARTS, SIZES

__all__ = ["analyse", "crossing", "history", "soft_steady"]


def history(summary: dict[str, Any]) -> dict[str, np.ndarray]:
    """The first particle's record of a run as arrays ``t, area, theta, D, omega, c``."""
    p = summary["particles"][0]
    out = {k: np.asarray([np.nan if v is None else v for v in p[k]], float) for k in _KEYS}
    out["c"] = np.asarray(p["centroid"], float)
    return out


_KEYS = ("t", "area", "theta", "D", "omega")


def _window(h: dict[str, np.ndarray], key: str, t0: float, t1: float) -> dict[str, float]:
    """Mean, standard deviation, least and largest value of ``key`` over ``t0 < t <= t1``."""
    sel = (h["t"] > t0 + 1e-9) & (h["t"] <= t1 + 1e-9) & np.isfinite(h[key])
    v = h[key][sel]
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
        "samples": int(v.size),
    }


def soft_steady(
    h: dict[str, np.ndarray], ca: float, t_end: float
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A soft particle's D / Ca and angle, and their means over the second half of the run.

    Args:
        h: The particle's history (:func:`history`).
        ca: The capillary number D is divided by.
        t_end: The run's end time; the window is ``[t_end / 2, t_end]``.

    Returns:
        The history with ``DCa`` and ``deg`` (the angle in degrees, in [-90, 90)) added,
        and the steady values: ``window``, ``D_over_Ca`` and ``theta_deg`` (means) with
        their ``_min``, ``_max`` and ``_last``, and the mean ``omega``.
    """
    h = {
        **h,
        "DCa": h["D"] / ca,
        "deg": np.degrees(np.remainder(h["theta"] + 0.5 * math.pi, math.pi) - 0.5 * math.pi),
    }
    d, th = _window(h, "DCa", t_end / 2, t_end), _window(h, "deg", t_end / 2, t_end)
    return h, {
        "window": [t_end / 2, t_end],
        "D_over_Ca": d["mean"],
        "D_over_Ca_min": d["min"],
        "D_over_Ca_max": d["max"],
        "D_over_Ca_last": float(h["DCa"][-1]),
        "theta_deg": th["mean"],
        "theta_deg_min": th["min"],
        "theta_deg_max": th["max"],
        "theta_deg_last": float(h["deg"][-1]),
        "omega": _window(h, "omega", t_end / 2, t_end)["mean"],
    }


def _drifts(h: dict[str, np.ndarray]) -> dict[str, float]:
    return {
        "area_change": float(np.max(np.abs(h["area"] / h["area"][0] - 1.0))),
        "centroid_drift": float(np.max(np.linalg.norm(h["c"] - h["c"][0], axis=1))),
        "centroid_final": [float(x) for x in h["c"][-1]],
    }


def crossing(t: np.ndarray, theta: np.ndarray, level: float) -> float | None:
    """The time a decreasing ``theta`` first reaches ``level`` (linear interpolation), or None."""
    below = np.nonzero(theta <= level)[0]
    if not below.size or below[0] == 0:
        return None
    k = below[0]
    return float(t[k - 1] + (level - theta[k - 1]) * (t[k] - t[k - 1]) / (theta[k] - theta[k - 1]))


def _rates(h: list[float], e: list[float]) -> list[float | None]:
    """Observed orders between consecutive sizes ``h`` of the errors ``e``."""
    out = []
    for (h1, e1), (h2, e2) in zip(zip(h, e), zip(h[1:], e[1:]), strict=False):
        ok = e1 != 0 and e2 != 0 and h1 != h2
        out.append(float(math.log(abs(e1 / e2)) / math.log(h1 / h2)) if ok else None)
    return out


def _cell(case) -> float:
    (L, H), (nx, ny) = (
        tuple(float(x) for x in case.values[k].split("x")) for k in ("box", "fluid")
    )
    return max(L / nx, H / ny)


def _disk_dt(cases: list, summaries: dict[str, dict], ref: float) -> dict[str, Any]:
    """The disk's mean omega at each mesh and dt over one window; extrapolated to dt = 0.

    The window is the last two thirds of the shortest run. Richardson's extrapolation from
    the two smallest steps (halved) with the order ``p`` observed at that mesh from three
    steps, or else at the finest mesh that has three: ``w + (w - w(2 dt)) / (2^p - 1)``.
    """
    t_end = min(c.values["t_end"] for c in cases)
    window = (t_end / 3, t_end)
    meshes = []
    for m in dict.fromkeys(c.info["fluid"] for c in cases):
        runs = sorted((c for c in cases if c.info["fluid"] == m), key=lambda c: -_dt(c))
        by_dt = []
        for c in runs:
            w = _window(history(summaries[c.id]), "omega", *window)["mean"]
            by_dt.append({"dt": _dt(c), "omega": w, "rel_error": (w - ref) / abs(ref)})
        row = {"fluid": m, "h": _cell(runs[0]), "by_dt": by_dt, "dt_order": None}
        if len(by_dt) > 2:
            d = [p["omega"] - q["omega"] for p, q in itertools.pairwise(by_dt)]
            row["dt_order"] = _rates([p["dt"] for p in by_dt[:-1]], d)[-1]
        meshes.append(row)
    orders = [r["dt_order"] for r in meshes if r["dt_order"] is not None]
    for row in meshes:
        by_dt, p = row["by_dt"], row["dt_order"]
        if p is None and orders:
            p, row["order_from"] = orders[-1], "the finest mesh with three steps"
        row["order_used"], row["omega_extrapolated"], row["rel_error_extrapolated"] = p, None, None
        if p is not None and len(by_dt) > 1 and math.isclose(by_dt[-2]["dt"], 2 * by_dt[-1]["dt"]):
            w, w2 = by_dt[-1]["omega"], by_dt[-2]["omega"]
            row["omega_extrapolated"] = x = w + (w - w2) / (2**p - 1)
            row["rel_error_extrapolated"] = (x - ref) / abs(ref)
    done = [r for r in meshes if r["rel_error_extrapolated"] is not None]
    rates = _rates([r["h"] for r in done], [r["rel_error_extrapolated"] for r in done])
    return {"window": list(window), "meshes": meshes, "rates": rates}


def _dt_soft(cases: list, summaries: dict[str, dict], t_at: float) -> dict[str, Any]:
    """A soft disk's D (and angle) at ``t_at`` for each dt; observed orders; extrapolation.

    The orders come from the differences between consecutive (halved) steps, which need no
    reference: ``p = log2(d(2 dt) / d(dt))``. The value extrapolated to dt = 0 is
    Richardson's from the two smallest steps with the last observed order; each step's
    error is given against it.
    """
    rows = []
    for c in sorted(cases, key=lambda c: -c.info["dt"]):
        h = history(summaries[c.id])
        D, th = float(np.interp(t_at, h["t"], h["D"])), float(np.interp(t_at, h["t"], h["theta"]))
        rows.append({"dt": c.info["dt"], "D": D, "D_over_Ca": D / c.info["Ca"], "theta": th})
    dts = [r["dt"] for r in rows]
    out: dict[str, Any] = {"time": t_at, "Ca": cases[0].info["Ca"], "fluid": cases[0].info["fluid"]}
    for key in ("D", "theta"):
        diffs = [a[key] - b[key] for a, b in itertools.pairwise(rows)]
        orders = _rates(dts[:-1], diffs)
        for r, d, p in zip(rows, [None, *diffs], [None, None, *orders], strict=False):
            r[f"{key}_difference"], r[f"{key}_order"] = d, p
        p = orders[-1] if orders else None
        x = None
        if p is not None and p > 0 and math.isclose(dts[-2], 2 * dts[-1]):
            x = rows[-1][key] + (rows[-1][key] - rows[-2][key]) / (2**p - 1)
        for r in rows:
            r[f"{key}_error"] = None if x is None else r[key] - x
        out[key] = {"orders": orders, "extrapolated": x, "order_used": p}
    out["rows"] = rows
    return out


def _dt(case) -> float:
    return float(Parameters.from_dict(case.values).dt)  # the problem's default if not given


def _disk(
    disk: list, disk_dt: list, summaries: dict[str, dict], refs: dict[str, dict], z: dict
) -> dict[str, Any]:
    """``disk``: the stiff disk's mean rate against the body-fitted one, per mesh, and rates."""
    ref = float(refs["disk"]["omega"])
    t0, t1 = z["disk"][2]
    rows = []
    for c in disk:
        h = history(summaries[c.id])
        w = _window(h, "omega", t0, t1)
        rows.append(
            {
                "fluid": c.info["fluid"],
                "h": _cell(c),
                "omega": w["mean"],
                "omega_std": w["std"],
                "error": w["mean"] - ref,
                "rel_error": (w["mean"] - ref) / abs(ref),
                **_drifts(h),
            }
        )
    hs, es = [r["h"] for r in rows], [r["error"] for r in rows]
    rates = _rates(hs, es)
    for r, p in zip(rows, [None, *rates], strict=True):
        r["rate"] = p
    fit = np.polyfit(np.log(hs), np.log(np.abs(es)), 1)[0] if len(rows) > 1 else None
    out = {
        "reference_omega": ref,
        "reference_mesh": refs["disk"]["mesh"],
        "unbounded_omega": -0.5,
        "window": [t0, t1],
        "rows": rows,
        "rates": rates,
        "fitted_rate": None if fit is None else float(fit),
    }
    if disk_dt:
        out["dt_extrapolation"] = _disk_dt(disk + disk_dt, summaries, ref)
    return out


def _ellipse(turn, summary: dict, refs: dict[str, dict]) -> dict[str, Any]:
    """``ellipse``: the full turn's period against the body-fitted orbit and Jeffery's."""
    h = history(summary)
    th0 = float(h["theta"][0])
    half, full = (
        crossing(h["t"], h["theta"], th0 - math.pi),
        crossing(h["t"], h["theta"], th0 - 2 * math.pi),
    )
    orbit = refs["orbit"]["orbit"]
    r = ELLIPSE["aspect"]
    jeffery = 2 * math.pi * (r + 1 / r)
    period = full if full is not None else (2 * half if half is not None else None)
    return {
        "fluid": turn.values["fluid"],
        "t_end": turn.values["t_end"],
        "theta0": th0,
        "t_half_turn": half,
        "period": full,
        "period_from_half_turn": None if half is None else 2 * half,
        "reference_period": orbit["period"],
        "jeffery_period": jeffery,
        "rel_error_reference": None if period is None else period / orbit["period"] - 1,
        "rel_error_jeffery": None if period is None else period / jeffery - 1,
        "reference_over_jeffery": orbit["period"] / jeffery,
        "orbit": {"phi": orbit["phi"], "omega": orbit["omega"]},
        "D_mean": float(np.mean(h["D"])),
        "turned": float(th0 - h["theta"][-1]),
        **_drifts(h),
    }


def _aspect(cases: list, summaries: dict[str, dict], refs: dict[str, dict]) -> dict[str, Any]:
    """``aspect``: other ellipses' periods from a quarter turn against their orbits."""
    rows = []
    for c in cases:
        h = history(summaries[c.id])
        th0, r = float(h["theta"][0]), c.info["aspect"]
        # from along the flow to across it: a quarter of the period (the rate is even
        # in the angle and has period pi, in the box as in unbounded shear)
        quarter = crossing(h["t"], h["theta"], th0 - math.pi / 2)
        ref = refs[f"orbit-a{r:g}"]["orbit"]["period"]
        period = None if quarter is None else 4 * quarter
        rows.append(
            {
                "aspect": r,
                "fluid": c.values["fluid"],
                "t_quarter_turn": quarter,
                "period": period,
                "reference_period": ref,
                "jeffery_period": 2 * math.pi * (r + 1 / r),
                "rel_error_reference": None if period is None else period / ref - 1,
                **_drifts(h),
            }
        )
    return {"rows": rows}


def _ellipse_dt(cases: list, turn, summaries: dict[str, dict], T: float) -> dict[str, Any]:
    """``dt``: the ellipse's angle at time ``T`` for several dt, differences and orders."""
    pts = [(c.info["dt"], history(summaries[c.id])) for c in [*cases, turn]]
    rows = sorted(
        ({"dt": dt, "theta": float(np.interp(T, h["t"], h["theta"]))} for dt, h in pts),
        key=lambda row: -row["dt"],
    )
    diffs = [a["theta"] - b["theta"] for a, b in itertools.pairwise(rows)]
    orders = _rates([r["dt"] for r in rows[:-1]], diffs)
    for r, d, p in zip(rows, [None, *diffs], [None, None, *orders], strict=False):
        r["difference"], r["order"] = d, p
    for r in rows:  # against the smallest step (no order assumed)
        r["minus_smallest"] = r["theta"] - rows[-1]["theta"]
    return {
        "time": T,
        "fluid": turn.values["fluid"],
        "rows": rows,
        "orders": orders,
        "turned_at_time": abs(rows[-1]["theta"] - float(pts[0][1]["theta"][0])),
    }


def _soft(cases: list, summaries: dict[str, dict]) -> dict[str, Any]:
    """``soft``: steady D / Ca and angle of the soft disks, beside the exact unbounded theory."""
    rows = []
    for c in cases:
        ca = c.info["Ca"]
        h, steady = soft_steady(history(summaries[c.id]), ca, c.values["t_end"])
        row = {
            "Ca": ca,
            "box": c.info["box"],
            "fluid": c.info["fluid"],
            "h": _cell(c),
            **steady,
            **_drifts(h),
        }
        # the unbounded exact theory (fsi_dlm.studies.elastic_disk_theory) of the particle
        # the run models: fluid viscosity inside (lam = 1) unless the SV sets remove it
        # (lam = 0)
        lam = 0.0 if Parameters.from_dict(c.values).fluid_stress else 1.0
        exact = steady_state(ca, lam)
        row.update(
            lam=lam,
            D_over_Ca_theory=exact.D_over_Ca,
            theta_theory=exact.theta_deg,
            omega_theory=exact.omega,
        )
        row["done_when"] = {
            "D_over_Ca_within_5pc": abs(row["D_over_Ca"] - 1) <= 0.05,
            "theta_within_3deg": abs(row["theta_deg"] - 45) <= 3,
        }
        rows.append(row)
    return {"rows": rows, "small_deformation": {"D_over_Ca": 1.0, "theta_deg": 45.0}}


def _elongation(cases: list, summaries: dict[str, dict], refs: dict[str, dict]) -> dict[str, Any]:
    """``elongation``: steady D against the body-fitted linearised deformation, per box."""
    rows = []
    for c in cases:
        h, s = history(summaries[c.id]), summaries[c.id]
        ref = refs[f"elong-box{c.info['box']}"]
        ca = 1.0 / (Parameters.from_dict(c.values).E / 3.0)
        D, D_ref = float(h["D"][-1]), float(ref["particles"][0]["D"][0])
        rows.append(
            {
                "box": c.info["box"],
                "fluid": c.values["fluid"],
                "h": _cell(c),
                "Ca_e": ca,
                "t": float(h["t"][-1]),
                "stopped": s.get("reason"),
                "D": D,
                "D_reference": D_ref,
                "D_over_2Ca": D / (2 * ca),
                "D_over_2Ca_reference": ref["D_over_2Ca"],
                "rel_diff": D / D_ref - 1,
                "reference_mesh": ref["mesh"],
                **_drifts(h),
            }
        )
    ref_rows = [
        {
            "box": int(k.removeprefix("elong-box")),
            "D": r["particles"][0]["D"][0],
            "D_over_2Ca": r["D_over_2Ca"],
            "mesh": r["mesh"],
        }
        for k, r in refs.items()
        if k.startswith("elong-box")
    ]
    return {"rows": rows, "references": sorted(ref_rows, key=lambda r: r["box"])}


def analyse(
    cases: list, summaries: dict[str, dict], refs: dict[str, dict], quick: bool
) -> dict[str, Any]:
    """Every number of the study from the runs' summaries and the references' (serial).

    Returns:
        The record: ``quick``, and per present part its table and conclusions.
    """
    z = SIZES[bool(quick)]
    by = {g: [c for c in cases if c.group == g] for g in {*PARTS, "disk-dt"}}
    rec: dict[str, Any] = {"study": "particle", "quick": bool(quick)}
    if by["disk"]:
        rec["disk"] = _disk(by["disk"], by["disk-dt"], summaries, refs, z)
    turn = next((c for c in cases if c.group == "ellipse"), None)
    if turn is not None and by["ellipse"] and "orbit" in refs:
        rec["ellipse"] = _ellipse(turn, summaries[turn.id], refs)
    if by["aspect"]:
        rec["aspect"] = _aspect(by["aspect"], summaries, refs)
    if by["dt"]:
        rec["dt"] = _ellipse_dt(by["dt"], turn, summaries, z["dt"][1])
    if by["dt-soft"]:
        rec["dt_soft"] = _dt_soft(by["dt-soft"], summaries, z["dt_soft"][2])
    if by["soft"]:
        rec["soft"] = _soft(by["soft"], summaries)
    if by["elongation"]:
        rec["elongation"] = _elongation(by["elongation"], summaries, refs)
    return rec
