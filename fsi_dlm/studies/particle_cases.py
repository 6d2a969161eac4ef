# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The cases of ``study particle``: its parts, its problems and its sizes (full and ``--quick``).

:func:`plan` lists the cases of the selected parts (:data:`PARTS`) and the
``reference`` command lines of the body-fitted solutions they are compared with.
"""

import math
from typing import Any

from fsi_dlm.studies.runner import Case

__all__ = ["ELLIPSE", "ELONG", "PARTS", "SHEAR", "SIZES", "STIFF_E", "plan"]

SHEAR, ELONG = "shear-particle", "elongation-particle"


#: The groups of cases (``--parts``); ``dt`` and ``ellipse`` share the full-turn ellipse run.
PARTS = ("disk", "disk-dt", "elongation", "soft", "dt", "ellipse", "soft-box", "aspect", "dt-soft")


STIFF_E = 3000.0  # Ca = eta gamma / (E / 3) = 1e-3


ELLIPSE = {"shape": "ellipse", "radius": 0.15, "aspect": 2.0, "angle": 0.0, "E": STIFF_E}


#: Sizes of the study (``--quick``: tiny cases for a test).
SIZES = {
    False: {
        "disk": (("64x32", "128x64", "256x128"), 3.0, (1.0, 3.0)),
        "disk_dt": ({"64x32": (0.01, 0.005), "128x64": (0.01, 0.005), "256x128": (0.01,)}, 1.5),
        "ellipse": ("128x64", 18.0),
        # aspect ratios, mesh; run to 0.3 x 1.1 x Jeffery's period (the box slows it ~10 %)
        "aspect": ((1.5, 3.0, 4.0), "128x64", 0.33),
        "dt": ((0.04, 0.01, 0.005), 2.0),
        # Ca, mesh, time of D, the steps (halved)
        "dt_soft": (0.2, "64x32", 0.4, (0.04, 0.02, 0.01, 0.005, 0.0025)),
        "soft": ((0.025, 0.05, 0.1, 0.2, 0.4), "128x64", 4.0, 0.2),
        "soft_box": (0.025, "4x2", "256x128", 3.0),
        "elongation": ((1, 2, 4), 24, 2.0, (1, 2, 4, 8)),
        "ref_disk": ["--h", "0.0125", "--h-solid", "0.005"],
        "ref_orbit": ["--h", "0.025", "--orbit", "24"],
        "ref_elong": 80,
        "ref_elong_solid": ["--h-solid", "0.01"],
    },
    True: {
        "disk": (("32x16", "48x24", "64x32"), 0.3, (0.1, 0.3)),
        "disk_dt": ({"32x16": (0.01, 0.005), "48x24": (0.01,)}, 0.3),
        "ellipse": ("48x24", 0.4),
        "aspect": ((3.0,), "64x32", 0.02),  # 48x24: the solid mesh size exceeds b
        "dt": ((0.08, 0.04), 0.4),
        "dt_soft": (0.2, "32x16", 0.2, (0.04, 0.02, 0.01)),
        "soft": ((0.1, 0.2), "32x16", 0.6, 0.2),
        "soft_box": (0.2, "4x2", "64x32", 0.4),
        "elongation": ((1, 2), 12, 0.6, (1, 2)),
        "ref_disk": ["--h", "0.05"],
        "ref_orbit": ["--h", "0.05", "--orbit", "6"],
        "ref_elong": 20,
        "ref_elong_solid": [],
    },
}


#: The stiff disk's ``reference`` options (radius 0.1 in the box 2x1).
_REF_DISK = ["--problem", SHEAR, "--radius", "0.1", "--box", "2x1"]


def _shear(fluid: str, t_end: float, **kw) -> dict[str, Any]:
    return {"problem": SHEAR, "box": kw.pop("box", "2x1"), "fluid": fluid, "t_end": t_end, **kw}


def _options(values: dict[str, Any]) -> list[str]:
    """Problem values as ``reference`` options: ``{"aspect": 2.0}`` -> ``--aspect 2``."""
    return [
        w
        for k, v in values.items()
        for w in (f"--{k.replace('_', '-')}", v if isinstance(v, str) else f"{v:g}")
    ]


def _disk_part(z: dict, parts: list[str]) -> tuple[list[Case], dict[str, list[str]]]:
    """``disk`` (three meshes) and ``disk-dt`` (smaller steps), with their reference."""
    cases: list[Case] = []
    refs: dict[str, list[str]] = {}
    if "disk" in parts:
        meshes, t_end, _ = z["disk"]
        for m in meshes:
            v = _shear(m, t_end, shape="disk", radius=0.1, E=STIFF_E)
            cases.append(Case(f"disk-F{m}", "disk", v, {"fluid": m}))
    if "disk-dt" in parts:  # the same disk at smaller steps, over a shorter time
        by_mesh, t_end = z["disk_dt"]
        for m, dts in by_mesh.items():
            for dt in dts:
                v = _shear(m, t_end, dt=dt, shape="disk", radius=0.1, E=STIFF_E)
                cases.append(Case(f"disk-F{m}-dt{dt:g}-t{t_end:g}", "disk-dt", v, {"fluid": m}))
    if "disk" in parts or "disk-dt" in parts:
        refs["disk"] = _REF_DISK + z["ref_disk"]
    return cases, refs


def _ellipse_part(z: dict, parts: list[str]) -> tuple[list[Case], dict[str, list[str]]]:
    """``ellipse`` (a full turn), ``dt`` (its angle for several dt) and ``aspect``."""
    cases: list[Case] = []
    refs: dict[str, list[str]] = {}
    mesh, t_turn = z["ellipse"]
    turn = Case(f"ellipse-F{mesh}", "ellipse", _shear(mesh, t_turn, **ELLIPSE), {"dt": 0.02})
    if "ellipse" in parts or "dt" in parts:
        cases.append(turn)
    if "ellipse" in parts:
        refs["orbit"] = [*_REF_DISK[:2], "--box", "2x1", *_options(ELLIPSE), *z["ref_orbit"]]
    if "dt" in parts:
        dts, t_dt = z["dt"]
        for dt in dts:
            v = _shear(mesh, t_dt, dt=dt, **ELLIPSE)
            cases.append(Case(f"ellipse-F{mesh}-dt{dt:g}-t{t_dt:g}", "dt", v, {"dt": dt}))
    if "aspect" in parts:
        aspects, m, frac = z["aspect"]
        for r in aspects:
            t_end = round(frac * 2 * math.pi * (r + 1 / r), 1)
            e = {**ELLIPSE, "aspect": r}
            cases.append(
                Case(
                    f"ellipse-a{r:g}-F{m}-t{t_end:g}",
                    "aspect",
                    _shear(m, t_end, **e),
                    {"aspect": r},
                )
            )
            refs[f"orbit-a{r:g}"] = [*_REF_DISK[:2], "--box", "2x1", "--fluid", m, *_options(e)]
            refs[f"orbit-a{r:g}"] += z["ref_orbit"]  # --fluid: the solid mesh size must fit
    return cases, refs


def _soft_part(z: dict, parts: list[str], quick: bool) -> list[Case]:
    """``dt-soft`` (a soft disk's transient), ``soft`` (Ca range) and ``soft-box`` (box 4x2)."""
    cases: list[Case] = []
    if "dt-soft" in parts:  # the transient of a soft disk: D at a fixed early time
        ca, m, t_d, dts = z["dt_soft"]
        for dt in dts:
            v = _shear(m, t_d, dt=dt, shape="disk", radius=0.1, E=3.0 / ca)
            info = {"Ca": ca, "fluid": m, "dt": dt}
            cases.append(Case(f"soft-Ca{ca:g}-F{m}-dt{dt:g}-t{t_d:g}", "dt-soft", v, info))
    cas, mesh, t_soft, snap = z["soft"]
    if "soft" in parts:
        for ca in cas:
            # the shape relaxes over a time ~ Ca / gamma: Ca = 0.4 needs longer than 4
            t_end = t_soft if quick else max(t_soft, 20 * ca)
            v = _shear(mesh, t_end, shape="disk", radius=0.1, E=3.0 / ca)
            fields = ca == snap
            cases.append(
                Case(
                    f"soft-Ca{ca:g}-box2x1-F{mesh}",
                    "soft",
                    v,
                    {"Ca": ca, "box": "2x1", "fluid": mesh},
                    fields=fields,
                    save_every=10 if fields else 0,
                )
            )
    if "soft-box" in parts:
        ca, box, mesh, t_end = z["soft_box"]
        v = _shear(mesh, t_end, box=box, shape="disk", radius=0.1, E=3.0 / ca)
        info = {"Ca": ca, "box": box, "fluid": mesh}
        cases.append(Case(f"soft-Ca{ca:g}-box{box}-F{mesh}", "soft", v, info))
    return cases


def _elongation_part(z: dict, parts: list[str]) -> tuple[list[Case], dict[str, list[str]]]:
    """``elongation``: a disk in planar elongation in three boxes, with references."""
    cases: list[Case] = []
    refs: dict[str, list[str]] = {}
    if "elongation" in parts:
        boxes, per_unit, t_end, ref_boxes = z["elongation"]
        for L in boxes:
            n = per_unit * L
            v = {"problem": ELONG, "box": f"{L}x{L}", "fluid": f"{n}x{n}", "t_end": t_end}
            cases.append(Case(f"elong-box{L}x{L}-F{n}x{n}", "elongation", v, {"box": L}))
        for L in ref_boxes:  # --fluid: the problem's own solid mesh size must fit the disk
            box, n = f"{L}x{L}", per_unit * L
            h = f"{L / z['ref_elong']:g}"
            refs[f"elong-box{L}"] = ["--problem", ELONG, "--box", box, "--fluid", f"{n}x{n}"]
            refs[f"elong-box{L}"] += ["--h", h, *z["ref_elong_solid"]]
    return cases, refs


def plan(quick: bool, parts: list[str] | None = None) -> tuple[list[Case], dict[str, list[str]]]:
    """The cases and the reference command lines of the selected parts.

    Args:
        quick: The tiny version.
        parts: Names of :data:`PARTS` (default all).

    Returns:
        ``(cases, references)``, references by id as ``reference`` arguments.
    """
    parts = list(PARTS) if parts is None else parts
    z = SIZES[bool(quick)]
    disk, disk_refs = _disk_part(z, parts)
    ellipse, ellipse_refs = _ellipse_part(z, parts)
    soft = _soft_part(z, parts, quick)
    elongation, elongation_refs = _elongation_part(z, parts)
    return disk + ellipse + soft + elongation, disk_refs | ellipse_refs | elongation_refs
