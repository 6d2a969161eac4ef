# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The 16 channel-bar cases that guard the paper's results while the code moves.

Four sets (B_V, D_V, D_SV, B_SV) x pseudo-time and steady x F(20x20) (solid
2x10) and F(50x50) (solid 5x25, the paper's), each run through the command
line (``python -m fsi_dlm run``) into a scratch folder; the left side of the
bar (``left_side`` in ``summary.json``) and the step count are kept.

Usage (from the repository root)::

    .venv/bin/python benchmarks/channel_bar_cases.py --out before.json
    .venv/bin/mpirun -n 2 ... is not needed: --np 2 runs every case on 2 ranks
    .venv/bin/python benchmarks/channel_bar_cases.py --np 2 --out before_np2.json
    .venv/bin/python benchmarks/channel_bar_cases.py --compare before.json after.json

``--compare`` prints the largest difference of the left side over the cases,
each field (positions, displacements, strains) relative to its own largest
magnitude, and fails (exit 1) above ``--tol`` (1e-12) or on a different step
count.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SETS = ("B_V", "D_V", "D_SV", "B_SV")
MESHES = {"F20": ("20x20", "2x10"), "F50": ("50x50", "5x25")}


def cases() -> dict[str, list[str]]:
    """Case name -> ``run`` options."""
    out = {}
    for mesh, (fluid, solid) in MESHES.items():
        for set_ in SETS:
            for steady in (False, True):
                name = f"{mesh}-{set_}-{'steady' if steady else 'pseudo'}"
                out[name] = [
                    "--fluid",
                    fluid,
                    "--solid",
                    solid,
                    "--set",
                    set_,
                    *(["--steady"] if steady else []),
                ]
    return out


def run_all(np_: int) -> dict[str, dict]:
    """Run every case; name -> {steps, converged, left_side}."""
    mpirun = Path(sys.executable).parent / "mpirun"
    prefix = [str(mpirun), "-n", str(np_)] if np_ > 1 else []
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, opts in cases().items():
            out = Path(tmp) / name
            cmd = [*prefix, sys.executable, "-m", "fsi_dlm", "run", *opts]
            cmd += ["--output", str(out), "--quiet"]
            subprocess.run(cmd, check=False, cwd=ROOT)
            summary = json.loads((out / "summary.json").read_text())
            results[name] = {
                "steps": summary["steps"],
                "converged": summary["converged"],
                "left_side": summary["left_side"],
            }
            print(f"{name}: steps {summary['steps']}, converged {summary['converged']}")
    return results


def compare(a: dict, b: dict, tol: float) -> int:
    """Print the worst relative left-side difference; 1 when above ``tol`` or steps differ.

    Each field of the left side (``y``, ``ux``, ``uy``, ``du``, ``eps11``, ``eps22``) is
    compared relative to its own largest magnitude in ``a``; a case's difference is the worst
    over its fields.
    """
    worst, bad = 0.0, False
    for name in a:
        la, lb = a[name]["left_side"], b[name]["left_side"]
        rel = 0.0
        for key, xa in la.items():
            xb = lb[key]
            if len(xa) != len(xb):
                print(f"{name}: {key} has {len(xa)} vs {len(xb)} entries")
                bad = True
                continue
            scale = max((abs(x) for x in xa), default=0.0) or 1.0
            diff = max((abs(x - y) for x, y in zip(xa, xb, strict=True)), default=0.0)
            rel = max(rel, diff / scale)
        same_steps = a[name]["steps"] == b[name]["steps"]
        bad |= not same_steps or rel > tol
        worst = max(worst, rel)
        print(f"{name}: rel diff {rel:.2e}, steps {a[name]['steps']} / {b[name]['steps']}")
    print(f"worst relative difference {worst:.2e} over {len(a)} cases")
    return 1 if bad else 0


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--np", type=int, default=1, help="MPI ranks per case")
    parser.add_argument("--out", type=Path, help="write the results here (JSON)")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    parser.add_argument("--tol", type=float, default=1e-12)
    args = parser.parse_args()
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        return compare(a, b, args.tol)
    results = run_all(args.np)
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
