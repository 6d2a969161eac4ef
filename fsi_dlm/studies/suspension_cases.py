# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The cases of ``study suspension``: its parts, its sizes (full and ``--quick``), :func:`plan`.

Every case is a ``shear-frame`` run (:mod:`fsi_dlm.problems.shear_frame`): one
stiff disk per frame at several area fractions (``dilute``), one elastic disk
over a range of Ca (``ca``), many disks at random positions (``multi``), the
frame size and the seeds (``frame``) and the mesh (``mesh``).
"""

from fsi_dlm.studies.runner import Case

__all__ = ["FRAME", "MULTI_E", "PARTS", "SIZES", "STIFF_E", "plan"]

#: The parts of the study (``--parts``).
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
