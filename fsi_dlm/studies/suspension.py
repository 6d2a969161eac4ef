# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study suspension``: the viscosity of suspensions in the sliding frame.

The cases are ``shear-frame`` runs (:func:`fsi_dlm.simulation.case.run_case` folders
``DIR/cases/<id>/``, read back when their ``summary.json`` holds the same parameters,
continued from their checkpoint when interrupted, as in ``study particle``):

``dilute``  one stiff disk per frame (Ca = 1e-5) at the area fractions ``phi`` of
            :data:`SIZES`: ``eta_eff / eta - 1`` against the meshed disk's ``phi``,
            the least-squares slope through the origin (and the linear coefficient of
            a fit ``a phi + b phi^2``) against the 2D dilute limit 2 of rigid disks
            (the 2D Einstein coefficient; e.g. Brady, Int. J. Multiphase Flow 10, 1984);
``ca``      one elastic disk per frame at phi = 0.05, Ca = eta gamma / mu over a range:
            ``eta_eff`` (mean over the last shear time) and the steady deformation D,
            against the dilute theory :func:`dilute_intrinsic_viscosity`;
``multi``   N disks at phi = 0.2 (random positions, seed 0; Ca = 1e-3) with the
            repulsion: ``eta_eff(t)``, its mean after ``gamma t = 2``, the closest
            approach of two particles, snapshots of the positions;
``frame``   the frame size and the seeds: ``16 L^2`` disks of the ``multi`` radius in
            ``L x L`` frames on the same cells (``64 L`` a side), several seeds each
            (the unit frame's seed 0 is the ``multi`` case): each run's mean
            ``eta_eff`` after ``gamma t = 2``, and per frame the mean over the seeds
            with its standard error;
``mesh``    the ``multi`` case's first steps (the same random configuration) on finer
            and finer cells: ``eta_eff`` at ``t = 0.1`` against the mesh, also per unit
            meshed area fraction (the disks' polygons grow with the mesh).

``--quick`` runs tiny versions (coarse meshes, a few steps) for a test. Writes
``DIR/suspension.json`` (every number), ``suspension_*.csv`` and the figures
``suspension_*.png`` into ``--figures`` (default ``DIR``), with
``suspension_study.json`` (the same record) there when that is another folder.
"""

import argparse
import itertools
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from fsi_dlm.io.files import atomic_write_bytes, csv_bytes
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.studies.particle import Case, _run_or_load, failed_status, run_study_command

__all__ = ["PARTS", "SIZES", "analyse", "main", "plan", "run_suspension_study"]

logger = logging.getLogger(__name__)

PARTS = ("dilute", "ca", "multi", "frame", "mesh")
FRAME = "shear-frame"
STIFF_E = 3.0e5  # Ca = 1e-5: rigid to the bulk stress's accuracy
MULTI_E = 3.0e3  # Ca = 1e-3

#: Sizes (``--quick``: a test). dilute: (mesh, phis, dt, t_end); ca: (mesh, phi, Cas, dt,
#: t_end per Ca, window); multi: (mesh, N, phi, dt, t_end, the mean's start).
SIZES = {
    False: {
        "dilute": ("64x64", (0.005, 0.01, 0.02, 0.03, 0.05), 0.02, 0.06),
        "ca": ("32x32", 0.05, (0.01, 0.05, 0.1, 0.2, 0.4), 0.02, (2.0, 2.0, 2.0, 4.0, 8.0), 1.0),
        "multi": ("64x64", 16, 0.2, 0.02, 10.0, 2.0),
        # frame: (phi, cells per unit length, dt, t_end, the mean's start,
        #         (frame side L, seeds) ...); N = 16 L^2 disks of the multi part's radius
        "frame": (
            0.2,
            64,
            0.02,
            10.0,
            2.0,
            ((0.5, (0, 1, 2)), (0.75, (0, 1, 2)), (1.0, (0, 1, 2)), (1.25, (0, 1, 2))),
        ),
        # mesh: (meshes, t_end) for the multi part's disks (seed 0), a few steps
        "mesh": (("32x32", "48x48", "64x64", "96x96", "128x128"), 0.1),
    },
    True: {
        "dilute": ("32x32", (0.02, 0.05), 0.02, 0.04),
        "ca": ("16x16", 0.05, (0.05, 0.2), 0.05, (0.2, 0.2), 0.1),
        "multi": ("16x16", 4, 0.2, 0.05, 0.2, 0.1),
        "frame": (0.2, 16, 0.05, 0.2, 0.1, ((1.0, (0, 1)), (1.5, (0,)))),
        "mesh": (("16x16", "24x24"), 0.1),
    },
}


def _many(mesh: str, n: int, phi: float, seed: int, dt: float, t_end: float) -> dict:
    """The values of a run with ``n`` nearly rigid disks (Ca = 1e-3) at random positions."""
    return {
        "problem": FRAME,
        "fluid": mesh,
        "particles": n,
        "area_fraction": phi,
        "seed": seed,
        "E": MULTI_E,
        "dt": dt,
        "t_end": t_end,
    }


def plan(quick: bool, parts: list[str] | None = None) -> list[Case]:
    """The cases of the selected parts."""
    parts = list(PARTS) if parts is None else parts
    z = SIZES[bool(quick)]
    cases = []
    if "dilute" in parts:
        mesh, phis, dt, t_end = z["dilute"]
        for phi in phis:
            v = {
                "problem": FRAME,
                "fluid": mesh,
                "particles": 1,
                "area_fraction": phi,
                "E": STIFF_E,
                "dt": dt,
                "t_end": t_end,
            }
            cases.append(Case(f"dilute-phi{phi:g}-F{mesh}", "dilute", v, {"phi": phi}))
    if "ca" in parts:
        mesh, phi, cas, dt, t_ends, window = z["ca"]
        for ca, t_end in zip(cas, t_ends, strict=True):
            v = {
                "problem": FRAME,
                "fluid": mesh,
                "particles": 1,
                "area_fraction": phi,
                "E": 3.0 / ca,
                "dt": dt,
                "t_end": t_end,
            }
            info = {"Ca": ca, "phi": phi, "window": window}
            cases.append(Case(f"ca-Ca{ca:g}-phi{phi:g}-F{mesh}", "ca", v, info))
    if "multi" in parts:
        mesh, n, phi, dt, t_end, start = z["multi"]
        v = _many(mesh, n, phi, 0, dt, t_end)
        info = {"N": n, "phi": phi, "start": start}
        cases.append(Case(f"multi-N{n}-phi{phi:g}-F{mesh}", "multi", v, info))
    if "frame" in parts:
        phi, per_unit, dt, t_end, start, frames = z["frame"]
        n_unit = z["multi"][1]  # disks in the unit frame: the multi part's radius throughout
        for side, seeds in frames:
            n = round(n_unit * side**2)
            cells = round(per_unit * side)
            mesh = f"{cells}x{cells}"
            for seed in seeds:
                v = {"frame": f"{side:g}x{side:g}", **_many(mesh, n, phi, seed, dt, t_end)}
                # the unit frame's seed 0 is the multi part's case (one run for both)
                name = (
                    f"multi-N{n}-phi{phi:g}-F{mesh}"
                    if side == 1.0 and seed == 0
                    else f"frame-L{side:g}-N{n}-seed{seed}-F{mesh}"
                )
                info = {"L": side, "N": n, "seed": seed, "phi": phi, "start": start}
                cases.append(Case(name, "frame", v, info))
    if "mesh" in parts:
        meshes, t_end = z["mesh"]
        _, n, phi, dt, _, _ = z["multi"]
        for mesh in meshes:
            v = _many(mesh, n, phi, 0, dt, t_end)
            info = {"N": n, "phi": phi}
            cases.append(Case(f"mesh-N{n}-phi{phi:g}-F{mesh}-t{t_end:g}", "mesh", v, info))
    return cases


# -- analysis --------------------------------------------------------------------------
def dilute_intrinsic_viscosity(ca: float, lam: float = 1.0) -> float:
    """``(eta_eff / eta - 1) / phi`` of a dilute suspension of elastic disks, steady shear.

    The bulk stress of a dilute suspension is ``2 eta E + phi <sigma - 2 eta D>_p``
    (Batchelor, J. Fluid Mech. 41, 1970: the particle's mean stress less the fluid's
    at the particle's rate). The steady disk of :func:`fsi_dlm.studies.elastic_disk_theory.steady_state`
    (homogeneous deformation ``B``, interior rate ``D``) carries ``sigma = mu B + 2 lam eta
    D - p I``, so the xy part per unit ``phi`` over ``eta gamma`` is ``B_xy / Ca + 2 (lam -
    1) D_xy`` (``eta = gamma = 1``). ``lam = 1`` is the DLM/FD particle of the D_V and B_V
    sets (the fictitious fluid's stress kept inside). Rigid limit ``Ca -> 0``: 2.
    Unbounded fluid, one particle: the frame's images add ``O(phi^2)``.
    """
    from fsi_dlm.studies.elastic_disk_theory import steady_state

    s = steady_state(ca, lam)
    D = 0.5 * (s.L + s.L.T)
    return float(s.B[0, 1] / ca + 2.0 * (lam - 1.0) * D[0, 1])


def _fit(phi: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least squares: ``y = s phi`` (through the origin) and ``y = a phi + b phi^2``."""
    s = float(phi @ y / (phi @ phi))
    out = {"slope_through_origin": s, "rel_error_vs_2": s / 2.0 - 1.0}
    if len(phi) >= 2:
        A = np.column_stack([phi, phi**2])
        (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
        out.update(linear_coefficient=float(a), quadratic_coefficient=float(b))
    return out


def analyse(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """The record: tables and fits of every part run (rank 0)."""
    from fsi_dlm.problems import shear_frame

    record: dict[str, Any] = {}
    dilute = [c for c in cases if c.group == "dilute"]
    if dilute:
        rows = []
        for c in dilute:
            s = summaries[c.id]
            phi = s["particles"][0]["area"][0]  # the frame's area is 1 x 1
            eta = s["bulk"]["eta_eff"][-1]
            rows.append(
                {
                    "phi_nominal": c.info["phi"],
                    "phi": phi,
                    "eta_eff": eta,
                    "intrinsic": (eta - 1.0) / phi,
                    "N1": s["bulk"]["N1"][-1],
                }
            )
        phi = np.array([r["phi"] for r in rows])
        y = np.array([r["eta_eff"] - 1.0 for r in rows])
        record["dilute"] = {"rows": rows, "fit": _fit(phi, y), "fluid": dilute[0].values["fluid"]}
    ca = [c for c in cases if c.group == "ca"]
    if ca:
        rows = []
        for c in ca:
            s = summaries[c.id]
            b = s["bulk"]
            t, eta = np.array(b["t"]), np.array(b["eta_eff"])
            late = t >= t[-1] - c.info["window"] - 1e-9
            track = s["particles"][0]
            rows.append(
                {
                    "Ca": c.info["Ca"],
                    "phi": track["area"][0],
                    "eta_eff": float(eta[late].mean()),
                    "eta_eff_dilute_theory": 1.0
                    + track["area"][0] * dilute_intrinsic_viscosity(c.info["Ca"]),
                    "eta_eff_range": float(eta[late].max() - eta[late].min()),
                    "N1": float(np.mean(np.array(b["N1"])[late])),
                    "D": track["D"][-1],
                    "t_end": float(t[-1]),
                }
            )
        e = [r["eta_eff"] for r in rows]
        record["ca"] = {
            "rows": rows,
            "decreasing": bool(all(a > b for a, b in itertools.pairwise(e))),
            "fluid": ca[0].values["fluid"],
        }
    multi = [c for c in cases if c.group == "multi"]
    if multi:
        c = multi[0]
        s = summaries[c.id]
        p = Parameters.from_dict(c.values, source=c.id)
        b = s["bulk"]
        t, eta = np.array(b["t"]), np.array(b["eta_eff"])
        late = t >= c.info["start"] - 1e-9
        closest = shear_frame.closest_approach(p, s["particles"])
        steps = max(s["steps"], 1)
        record["multi"] = {
            "N": c.info["N"],
            "phi": c.info["phi"],
            "phi_meshed": float(sum(r["area"][0] for r in s["particles"])),
            "fluid": c.values["fluid"],
            "t_reached": float(t[-1]) if t.size else 0.0,
            "converged": bool(s["converged"]),
            "reason": s.get("reason"),
            "eta_eff_mean": float(eta[late].mean()) if late.any() else None,
            "eta_eff_std": float(eta[late].std()) if late.any() else None,
            "mean_from_t": c.info["start"],
            "closest_gap": closest["gap"],
            "closest_at_t": closest["t"],
            "closest_pair": closest["pair"],
            "radius": shear_frame.radius(p),
            "overlap_tolerance": shear_frame.OVERLAP_CELLS * shear_frame.fluid_cell(p),
            "repulsion_range": shear_frame.repulsion_range(p),
            "seconds_per_step": float(s["timings"].get("total_s", 0.0)) / steps,
            "mpi_size": s.get("mpi_size"),
            "t": b["t"],
            "eta_eff": b["eta_eff"],
        }
    frame = [c for c in cases if c.group == "frame"]
    if frame:
        record["frame"] = _frame_record(frame, summaries)
    mesh = [c for c in cases if c.group == "mesh"]
    if mesh:
        rows = []
        for c in mesh:
            s = summaries[c.id]
            p = Parameters.from_dict(c.values, source=c.id)
            phi = float(sum(r["area"][0] for r in s["particles"])) / (p.frame[0] * p.frame[1])
            eta = s["bulk"]["eta_eff"][-1]
            rows.append(
                {
                    "fluid": c.values["fluid"],
                    "h": shear_frame.fluid_cell(p),
                    "cells_per_radius": shear_frame.radius(p) / shear_frame.fluid_cell(p),
                    "phi_meshed": phi,
                    "t": s["bulk"]["t"][-1],
                    "eta_eff": eta,
                    # per unit meshed area: the polygons' area grows with the mesh
                    "eta_eff_minus_1_per_phi": (eta - 1.0) / phi,
                }
            )
        finest = rows[-1]
        for r in rows:
            r["change_to_finest"] = r["eta_eff"] - finest["eta_eff"]
            r["change_to_finest_per_phi"] = (
                r["eta_eff_minus_1_per_phi"] - finest["eta_eff_minus_1_per_phi"]
            )
        record["mesh"] = {"rows": rows, "N": mesh[0].info["N"], "seed": 0}
    return record


def _frame_record(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """Frame size and seeds: each run's mean ``eta_eff``, and their mean and spread per frame.

    Each run's mean is over ``gamma t >= start``; its standard error is estimated
    with one independent sample per shear time (the stress's correlation time,
    about one shear time in the unit frame's run). Per frame side ``L``: the mean
    over the seeds, their sample standard deviation and its standard error
    ``std / sqrt(seeds)``.
    """
    from fsi_dlm.problems import shear_frame

    rows = []
    for c in cases:
        s = summaries[c.id]
        p = Parameters.from_dict(c.values, source=c.id)
        b = s["bulk"]
        t, eta = np.array(b["t"]), np.array(b["eta_eff"])
        late = t >= c.info["start"] - 1e-9
        span = float(t[late][-1] - t[late][0]) * p.shear_rate if late.sum() > 1 else 0.0
        closest = shear_frame.closest_approach(p, s["particles"])
        rows.append(
            {
                "L": c.info["L"],
                "N": c.info["N"],
                "seed": c.info["seed"],
                "fluid": c.values["fluid"],
                "phi_meshed": float(sum(r["area"][0] for r in s["particles"]))
                / (p.frame[0] * p.frame[1]),
                "t_reached": float(t[-1]) if t.size else 0.0,
                "converged": bool(s["converged"]),
                "eta_eff_mean": float(eta[late].mean()) if late.any() else None,
                "eta_eff_std": float(eta[late].std()) if late.any() else None,
                "eta_eff_sem": float(eta[late].std() / math.sqrt(max(span, 1.0)))
                if late.any()
                else None,
                "N1_mean": float(np.mean(np.array(b["N1"])[late])) if late.any() else None,
                "closest_gap": closest["gap"],
                "closest_gap_cells": closest["gap"] / shear_frame.fluid_cell(p),
                "seconds_per_step": float(s["timings"].get("total_s", 0.0)) / max(s["steps"], 1),
                "id": c.id,
            }
        )
    frames = []
    for side in sorted({r["L"] for r in rows}):
        mine = [
            r for r in rows if r["L"] == side and r["converged"] and r["eta_eff_mean"] is not None
        ]
        e = np.array([r["eta_eff_mean"] for r in mine])
        n1 = np.array([r["N1_mean"] for r in mine])
        std = float(e.std(ddof=1)) if e.size > 1 else None
        frames.append(
            {
                "L": side,
                "N": mine[0]["N"] if mine else None,
                "seeds": len(mine),
                "eta_eff_mean": float(e.mean()) if e.size else None,
                "eta_eff_seed_std": std,
                "eta_eff_sem": std / math.sqrt(e.size) if e.size > 1 else None,
                "N1_mean": float(n1.mean()) if n1.size else None,
            }
        )
    return {
        "rows": rows,
        "frames": frames,
        "mean_from_t": cases[0].info["start"],
        "phi": cases[0].info["phi"],
        # a run stops (exit 3) on an overlap: every run converged means none overlapped
        "all_converged": bool(all(r["converged"] for r in rows)),
    }


# -- figures -----------------------------------------------------------------------------
def _png(fig) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def draw(record: dict, cases: list[Case], summaries: dict[str, dict]) -> dict[str, bytes]:
    """The figures ``suspension_*.png`` of the parts in the record."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    out = {}
    if "dilute" in record:
        d = record["dilute"]
        phi = np.array([r["phi"] for r in d["rows"]])
        y = np.array([r["eta_eff"] - 1.0 for r in d["rows"]])
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.plot(phi, y, "o", label=f"one stiff disk per frame, F({d['fluid']})")
        x = np.linspace(0, phi.max() * 1.1, 50)
        s = d["fit"]["slope_through_origin"]
        ax.plot(x, s * x, "-", label=f"fit through 0: slope {s:.3f}")
        ax.plot(x, 2 * x, "k--", label="2D dilute limit: 2 phi")
        ax.set_xlabel("area fraction phi (meshed disk)")
        ax.set_ylabel("eta_eff / eta - 1")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        out["suspension_dilute.png"] = _png(fig)
    if "ca" in record:
        rows = record["ca"]["rows"]
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.semilogx([r["Ca"] for r in rows], [r["eta_eff"] for r in rows], "o-", label="DLM/FD")
        ax.semilogx(
            [r["Ca"] for r in rows],
            [r["eta_eff_dilute_theory"] for r in rows],
            "k--",
            label="dilute theory (one disk, unbounded)",
        )
        ax.legend(fontsize=8)
        ax.set_xlabel("Ca = eta gamma / mu")
        ax.set_ylabel("eta_eff / eta")
        ax.set_title(f"elastic disk, phi = {rows[0]['phi']:.3f}, F({record['ca']['fluid']})")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        out["suspension_ca.png"] = _png(fig)
    if "multi" in record:
        m = record["multi"]
        c = next(c for c in cases if c.group == "multi")
        s = summaries[c.id]
        p = Parameters.from_dict(c.values, source=c.id)
        fig, axes = plt.subplots(
            1, 4, figsize=(15, 3.8), gridspec_kw={"width_ratios": [2, 1, 1, 1]}
        )
        axes[0].plot(m["t"], m["eta_eff"])
        axes[0].set_xlabel("gamma t")
        axes[0].set_ylabel("eta_eff / eta")
        axes[0].set_title(f"{m['N']} disks, phi = {m['phi']:g}, F({m['fluid']})")
        axes[0].grid(alpha=0.3)
        t = np.array(s["particles"][0]["t"])
        L, H = p.frame
        for ax, frac in zip(axes[1:], (0.0, 0.5, 1.0), strict=True):
            k = round(frac * (len(t) - 1))
            shift = p.shift + p.shear_rate * H * t[k]
            for r in s["particles"]:
                x, y = r["centroid"][k]
                n = round(y / H)
                x, y = x - n * shift, y - n * H
                x = (x + L / 2) % L - L / 2
                # the ellipse of the same area and second moments: L / B = (1 + D) / (1 - D)
                req, D = math.sqrt(r["area"][k] / math.pi), r["D"][k]
                a, b = req * math.sqrt((1 + D) / (1 - D)), req * math.sqrt((1 - D) / (1 + D))
                for dx in (-L, 0.0, L):
                    for dy, sx in ((-H, -shift), (0.0, 0.0), (H, shift)):
                        ax.add_patch(
                            Ellipse(
                                (x + dx + sx, y + dy),
                                2 * a,
                                2 * b,
                                angle=math.degrees(r["theta"][k]),
                                fc="tab:blue",
                                ec="k",
                                lw=0.5,
                            )
                        )
            ax.set_xlim(-L / 2, L / 2)
            ax.set_ylim(-H / 2, H / 2)
            ax.set_aspect("equal")
            ax.set_title(f"gamma t = {t[k]:.2f}")
            ax.set_xticks([])
            ax.set_yticks([])
        fig.tight_layout()
        out["suspension_multi.png"] = _png(fig)
    if "frame" in record:
        f = record["frame"]
        fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
        sides = sorted({r["L"] for r in f["rows"]})
        colours = dict(zip(sides, plt.cm.viridis(np.linspace(0, 0.85, len(sides))), strict=True))
        for r in f["rows"]:
            b = summaries[r["id"]]["bulk"]
            label = f"L = {r['L']:g} (N = {r['N']})" if r["seed"] == 0 else None
            ax.plot(b["t"], b["eta_eff"], color=colours[r["L"]], lw=0.8, label=label)
        ax.axvline(f["mean_from_t"], color="k", lw=0.5, ls=":")
        ax.set_xlabel("gamma t")
        ax.set_ylabel("eta_eff / eta")
        ax.set_title(f"phi = {f['phi']:g}, every seed and frame (the same disks and cells)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        for r in f["rows"]:
            if r["eta_eff_mean"] is not None:
                bx.plot(
                    1.0 / r["N"], r["eta_eff_mean"], "o", color=colours[r["L"]], ms=4, alpha=0.6
                )
        g = [m for m in f["frames"] if m["eta_eff_mean"] is not None]
        bx.errorbar(
            [1.0 / m["N"] for m in g],
            [m["eta_eff_mean"] for m in g],
            yerr=[m["eta_eff_sem"] or 0.0 for m in g],
            fmt="ks-",
            capsize=3,
            label="mean over seeds (standard error)",
        )
        bx.set_xlabel("1 / N (N disks in the L x L frame)")
        bx.set_ylabel(f"mean eta_eff / eta, gamma t >= {f['mean_from_t']:g}")
        bx.set_xlim(left=0)
        bx.legend(fontsize=8)
        bx.grid(alpha=0.3)
        fig.tight_layout()
        out["suspension_frame.png"] = _png(fig)
    if "mesh" in record:
        rows = record["mesh"]["rows"]
        k = [r["cells_per_radius"] for r in rows]
        fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8))
        ax.plot(k, [r["eta_eff"] for r in rows], "o-")
        ax.set_ylabel(f"eta_eff / eta at gamma t = {rows[0]['t']:g}")
        bx.plot(k, [r["eta_eff_minus_1_per_phi"] for r in rows], "s-")
        bx.set_ylabel("(eta_eff / eta - 1) / phi (meshed)")
        for a in (ax, bx):
            a.set_xlabel("disk radius in fluid cells")
            a.grid(alpha=0.3)
        ax.set_title(f"{record['mesh']['N']} disks, seed 0: the same configuration")
        fig.tight_layout()
        out["suspension_mesh.png"] = _png(fig)
    return out


# -- running ----------------------------------------------------------------------------
TABLES = {
    "dilute": ["phi_nominal", "phi", "eta_eff", "intrinsic", "N1"],
    "ca": ["Ca", "phi", "eta_eff", "eta_eff_dilute_theory", "eta_eff_range", "N1", "D", "t_end"],
    "mesh": [
        "fluid",
        "cells_per_radius",
        "phi_meshed",
        "t",
        "eta_eff",
        "eta_eff_minus_1_per_phi",
        "change_to_finest",
        "change_to_finest_per_phi",
    ],
    "frame": [
        "L",
        "N",
        "seed",
        "fluid",
        "phi_meshed",
        "t_reached",
        "eta_eff_mean",
        "eta_eff_std",
        "eta_eff_sem",
        "N1_mean",
        "closest_gap_cells",
    ],
}


def run_suspension_study(
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    quick: bool = False,
    parts: list[str] | None = None,
    figures_dir: Path | None = None,
    draw_figures: bool = True,
) -> dict[str, Any]:
    """Run (or read back) the cases, then write the record, tables and figures.

    Returns:
        The record (``suspension.json``), the same on every rank.

    Note:
        Collective.
    """
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    cases = plan(quick, parts)
    t0 = time.perf_counter()
    if comm.rank == 0:
        for d in (outdir / "cases", figures_dir):
            d.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    summaries, rows = {}, []
    for k, case in enumerate(cases, start=1):
        if case.id in summaries:  # a case of two parts (the unit frame's seed 0)
            continue
        logger.info("study suspension: case %d of %d, %s", k, len(cases), case.id)
        summary, reused = _run_or_load(case, outdir / "cases" / case.id, comm)
        summaries[case.id] = summary
        rows.append(
            {
                "id": case.id,
                "group": case.group,
                "status": "done" if summary["converged"] else "failed",
                "reason": summary.get("reason"),
                "steps": summary["steps"],
                "wall_s": float(summary["timings"].get("total_s", 0.0)),
                "reused": reused,
            }
        )
    record, error = None, None
    if comm.rank == 0:
        try:
            record = analyse(cases, summaries)
            record.update(cases=rows, quick=bool(quick), mpi_size=comm.size)
            record["wall_s"] = round(time.perf_counter() - t0, 2)
            files = []
            for part, columns in TABLES.items():
                if part in record:
                    name = figures_dir / f"suspension_{part}.csv"
                    atomic_write_bytes(name, csv_bytes(record[part]["rows"], columns))
                    files.append(str(name))
            if draw_figures:
                for name, data in draw(record, cases, summaries).items():
                    atomic_write_bytes(figures_dir / name, data)
                    files.append(str(figures_dir / name))
            if figures_dir.resolve() != outdir.resolve():
                files.append(str(figures_dir / "suspension_study.json"))
            record["files"] = files
            text = (json.dumps(record, indent=1) + "\n").encode()
            atomic_write_bytes(outdir / "suspension.json", text)
            if figures_dir.resolve() != outdir.resolve():  # the record next to the figures
                atomic_write_bytes(figures_dir / "suspension_study.json", text)
        except Exception as e:  # passed on, so that no rank waits forever
            logger.exception("study suspension: the analysis or the figures failed")
            error = f"{type(e).__name__}: {e}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study suspension: {error}")
    return comm.bcast(record, root=0)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study suspension``.

    Returns:
        0 when every case ran to its end, 3 when one failed, 128 + signal number when
        interrupted (rerun the same command to continue).
    """
    record = run_study_command(
        args, "suspension", PARTS, run_suspension_study, draw_figures=not args.no_figures
    )
    return record if isinstance(record, int) else failed_status(record, "suspension")
