# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The cases of ``study particle``: its parts, its problems and its sizes (full and ``--quick``)."""

__all__ = ["ELLIPSE", "ELONG", "PARTS", "SHEAR", "SIZES", "STIFF_E"]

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
