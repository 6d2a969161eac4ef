# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The numbers of ``study suspension`` from its runs (rank 0).

:func:`analyse` turns the runs' ``summary.json`` (the bulk stress and each
particle's history) into the study's record, one entry per part run:
``dilute`` (``eta_eff / eta - 1`` against ``phi``, fitted, against the 2D
dilute limit 2), ``ca`` (``eta_eff`` against Ca beside the dilute theory
:func:`dilute_intrinsic_viscosity`), ``multi`` (``eta_eff(t)``, its mean, the
closest approach), ``frame`` (the mean over seeds per frame size, with its
standard error) and ``mesh`` (``eta_eff`` against the mesh).
"""

import itertools
import math
from typing import Any

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.studies.runner import Case
from fsi_dlm.studies.suspension_cases import PARTS

__all__ = ["analyse", "dilute_intrinsic_viscosity"]


def dilute_intrinsic_viscosity(ca: float, lam: float = 1.0) -> float:
    """``(eta_eff / eta - 1) / phi`` of a dilute suspension of elastic disks, steady shear.

    The bulk stress of a dilute suspension is ``2 eta E + phi <sigma - 2 eta D>_p``
    (Batchelor, J. Fluid Mech. 41, 1970: the particle's mean stress less the fluid's
    at the particle's rate). The steady disk of
    :func:`fsi_dlm.studies.elastic_disk_theory.steady_state` (homogeneous deformation
    ``B``, interior rate ``D``) carries ``sigma = mu B + 2 lam eta D - p I``, so the xy
    part per unit ``phi`` over ``eta gamma`` is ``B_xy / Ca + 2 (lam - 1) D_xy``
    (``eta = gamma = 1``). ``lam = 1`` is the DLM/FD particle of the D_V and B_V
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


def _dilute_record(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """``dilute``: ``eta_eff`` per area fraction (the meshed disk's), and the fits."""
    rows = []
    for c in cases:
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
    return {"rows": rows, "fit": _fit(phi, y), "fluid": cases[0].values["fluid"]}


def _ca_record(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """``ca``: ``eta_eff`` (mean over the last window) and D per Ca, beside the dilute theory."""
    rows = []
    for c in cases:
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
    return {
        "rows": rows,
        "decreasing": bool(all(a > b for a, b in itertools.pairwise(e))),
        "fluid": cases[0].values["fluid"],
    }


def _multi_record(c: Case, s: dict[str, Any]) -> dict[str, Any]:
    """``multi``: ``eta_eff(t)`` of the N disks, its late mean, the closest approach."""
    from fsi_dlm.problems import shear_frame

    p = Parameters.from_dict(c.values, source=c.id)
    b = s["bulk"]
    t, eta = np.array(b["t"]), np.array(b["eta_eff"])
    late = t >= c.info["start"] - 1e-9
    closest = shear_frame.closest_approach(p, s["particles"])
    steps = max(s["steps"], 1)
    return {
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


def _mesh_record(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """``mesh``: ``eta_eff`` of the same configuration on finer cells, and its change."""
    from fsi_dlm.problems import shear_frame

    rows = []
    for c in cases:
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
    return {"rows": rows, "N": cases[0].info["N"], "seed": 0}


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


def analyse(cases: list[Case], summaries: dict[str, dict]) -> dict[str, Any]:
    """The record: tables and fits of every part run (rank 0)."""
    record: dict[str, Any] = {}
    by_part = {part: [c for c in cases if c.group == part] for part in PARTS}
    if by_part["dilute"]:
        record["dilute"] = _dilute_record(by_part["dilute"], summaries)
    if by_part["ca"]:
        record["ca"] = _ca_record(by_part["ca"], summaries)
    if by_part["multi"]:
        c = by_part["multi"][0]
        record["multi"] = _multi_record(c, summaries[c.id])
    if by_part["frame"]:
        record["frame"] = _frame_record(by_part["frame"], summaries)
    if by_part["mesh"]:
        record["mesh"] = _mesh_record(by_part["mesh"], summaries)
    return record
