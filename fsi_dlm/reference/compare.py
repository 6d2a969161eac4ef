# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm compare RUN_DIR REFERENCE_DIR``: a run's solids against a reference.

``RUN_DIR`` is a results folder of ``python -m fsi_dlm run`` (or another
reference): ``summary.json`` (its ``solids`` list names the solids; a folder
without one has a single solid) and per solid the XDMF/HDF5 files of
:mod:`fsi_dlm.io.fields`: ``solid.h5`` with one solid, ``solid_<name>.h5`` with
several (found by the file's ``solid`` attribute, else by its name).
``REFERENCE_DIR`` is a folder of ``python -m fsi_dlm reference --problem``
(:mod:`fsi_dlm.reference.generic`), whose solid files hold the exact P2
displacement (group ``/P2``).

Per solid, the reference's P2 field is evaluated exactly at the run's solid
nodes (each node located in a reference triangle; a node just outside the
reference solid, as on a curved boundary whose chords differ, takes the
polynomial of the nearest triangle), and the command prints and writes to
``RUN_DIR/compare.json``::

    {"reference": ..., "solids": [{"name": ..., "max_rel": ..., "max_rel_vector": ...,
                                   "nodes": ..., "max_displacement": ...}, ...]}

``max_rel`` is ``max_i | |u_run(x_i)| - |u_ref(x_i)| | / max_i |u_run(x_i)|``
over the run's nodes ``x_i`` (the difference of the displacement magnitudes
relative to the run's largest one); ``max_rel_vector`` the same with
``|u_run - u_ref|``. Both are ``null`` when the run's displacement is zero.

Reading is serial (rank 0, h5py); the result is broadcast. Missing folders
or files, solids that do not match by name and nodes far outside the
reference solid raise :class:`~fsi_dlm.errors.ConfigError`.
"""

import argparse
import json
import re
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from fsi_dlm.errors import ConfigError
from fsi_dlm.io.files import atomic_write_json

__all__ = ["add_arguments", "compare", "evaluate_p2", "locate", "main"]

#: A node whose best barycentric coordinate is below this lies outside the reference.
OUTSIDE = -0.25


# -- P2 evaluation ------------------------------------------------------------------------
def _barycentric(tri: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points ``x`` (..., 2) in triangles ``tri`` (..., 3, 2)."""
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]
    e1, e2, d = b - a, c - a, x - a
    det = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    l1 = (d[..., 0] * e2[..., 1] - d[..., 1] * e2[..., 0]) / det
    l2 = (e1[..., 0] * d[..., 1] - e1[..., 1] * d[..., 0]) / det
    return np.stack([1.0 - l1 - l2, l1, l2], axis=-1)


def locate(
    tri: npt.NDArray[np.float64], x: npt.NDArray[np.float64]
) -> tuple[np.ndarray, np.ndarray]:
    """The triangle holding each point, or the nearest one, and the barycentric coordinates.

    A uniform grid of buckets (about one triangle each) gives each point its
    candidates; a point found in none is matched against every triangle. The
    triangle chosen maximises the smallest barycentric coordinate (>= 0 inside).

    Args:
        tri: Triangle vertices, (m, 3, 2).
        x: Points, (n, 2).

    Returns:
        ``(cells, lam)``: the triangle of each point (n,) and its barycentric
        coordinates there (n, 3).
    """
    m, n = len(tri), len(x)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    origin, extent = lo.min(axis=0), hi.max(axis=0) - lo.min(axis=0)
    size = max(float(np.median((hi - lo).max(axis=1))), 1e-300)
    nb = np.clip(np.ceil(extent / size).astype(int), 1, max(1, int(np.sqrt(4 * m)) + 1))
    step = np.where(extent > 0, extent / nb, 1.0)

    def bucket(p):
        return np.clip(np.floor((p - origin) / step).astype(int), 0, nb - 1)

    i0, i1 = bucket(lo), bucket(hi)
    pairs_t, pairs_b = [], []
    for dx in range(int((i1 - i0)[:, 0].max()) + 1):
        for dy in range(int((i1 - i0)[:, 1].max()) + 1):
            t = np.flatnonzero((i0[:, 0] + dx <= i1[:, 0]) & (i0[:, 1] + dy <= i1[:, 1]))
            pairs_t.append(t)
            pairs_b.append((i0[t, 0] + dx) * nb[1] + i0[t, 1] + dy)
    tids, bids = np.concatenate(pairs_t), np.concatenate(pairs_b)
    order = np.argsort(bids, kind="stable")
    tids, bids = tids[order], bids[order]
    counts = np.bincount(bids, minlength=int(nb.prod()))
    start = np.concatenate([[0], np.cumsum(counts)])
    k = max(int(counts.max(initial=0)), 1)
    table = np.full((len(counts), k), -1, dtype=np.int64)
    slot = np.arange(len(tids)) - start[bids]
    table[bids, slot] = tids
    ib = bucket(x)
    cand = table[ib[:, 0] * nb[1] + ib[:, 1]]  # (n, k)
    lam = _barycentric(tri[np.maximum(cand, 0)], x[:, None, :])
    score = np.where(cand >= 0, lam.min(axis=2), -np.inf)
    best = np.argmax(score, axis=1)
    cells = cand[np.arange(n), best]
    found = score[np.arange(n), best] >= -1e-12
    for chunk in np.array_split(np.flatnonzero(~found), max(1, (~found).sum() * m // 2_000_000)):
        if len(chunk):
            s = _barycentric(tri[None], x[chunk, None, :]).min(axis=2)
            cells[chunk] = np.argmax(s, axis=1)
    return cells, _barycentric(tri[cells], x)


def evaluate_p2(
    points: np.ndarray, cells: np.ndarray, values: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A P2 field on triangles at the points ``x`` (exact on straight-sided triangles).

    Args:
        points: The P2 nodes, (N, 2).
        cells: Node indices per triangle, (m, 6), ordered ``v0, v1, v2, m12, m02, m01``.
        values: The field at the nodes, (N, c).
        x: Where to evaluate, (n, 2).

    Returns:
        ``(f, inside)``: the values (n, c) and each point's smallest barycentric
        coordinate in its triangle (>= 0 inside, negative outside).
    """
    tri = points[cells[:, :3]]
    where, lam = locate(tri, x)
    l0, l1, l2 = lam[:, 0], lam[:, 1], lam[:, 2]
    basis = np.stack(
        [
            l0 * (2 * l0 - 1),
            l1 * (2 * l1 - 1),
            l2 * (2 * l2 - 1),
            4 * l1 * l2,
            4 * l0 * l2,
            4 * l0 * l1,
        ],
        axis=1,
    )
    f = np.einsum("nk,nkc->nc", basis, values[cells[where]])
    return f, lam.min(axis=1)


# -- reading the folders ------------------------------------------------------------------
def _summary(folder: Path, what: str) -> dict[str, Any]:
    if not folder.is_dir():
        raise ConfigError(f"{what} = {str(folder)!r}: no such folder")
    path = folder / "summary.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{what} = {str(folder)!r}: has no summary.json") from None
    except (OSError, ValueError) as e:
        raise ConfigError(f"{what}: {str(path)!r} cannot be read ({e})") from None


def _h5(path: Path, what: str, read) -> Any:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return read(f)
    except FileNotFoundError:
        raise ConfigError(f"{what}: {str(path)!r} is missing") from None
    except (OSError, KeyError, ValueError) as e:
        raise ConfigError(f"{what}: {str(path)!r} is not a solid file ({e})") from None


def _run_files(run: Path, names: list[str | None]) -> dict[str | None, Path]:
    """The solid file of each run solid (``solid`` attribute, else ``solid_<name>.h5``)."""
    by_attr: dict[str, Path] = {}
    for path in sorted(run.glob("solid*.h5")):
        if path.stem.endswith("_deformed"):
            continue
        attr = _h5(path, "run", lambda f: f.attrs.get("solid"))
        if attr is not None:
            by_attr.setdefault(str(attr), path)
    out = {}
    for name in names:
        stem = None if name is None else re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")
        path = by_attr.get(name) if name is not None else None
        if path is None and stem and (run / f"solid_{stem}.h5").is_file():
            path = run / f"solid_{stem}.h5"
        if path is None and len(names) == 1:
            path = run / "solid.h5"
        if path is None or not path.is_file():
            label = "the solid" if name is None else f"solid {name!r}"
            raise ConfigError(
                f"run = {str(run)!r}: no file of {label} (solid.h5 or solid_<name>.h5)"
            )
        out[name] = path
    return out


def _read_run_solid(path: Path) -> tuple[np.ndarray, np.ndarray]:
    from fsi_dlm.io.readback import read_h5_fields

    try:
        data = read_h5_fields(path, ["displacement"])
    except (OSError, KeyError, ValueError) as e:
        raise ConfigError(f"run: {str(path)!r} has no displacement field ({e})") from None
    return np.asarray(data["geometry"], dtype=float), np.asarray(data["displacement"], dtype=float)


def _read_reference_solid(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    def read(f):
        g = f["P2"]
        return g["points"][:, :2], g["cells"][:].astype(np.int64), g["displacement"][:, :2]

    return _h5(path, "reference", read)


def compare(run: Path, reference: Path) -> dict[str, Any]:
    """Compare the solids of a run folder with a reference folder (serial).

    Returns:
        ``{"reference": ..., "solids": [{"name", "max_rel", "max_rel_vector",
        "nodes", "max_displacement"}, ...]}`` in the run's order of solids.

    Raises:
        ConfigError: Missing folders or files, solids that do not match by
            name, run nodes far outside the reference solid.
    """
    run, reference = Path(run), Path(reference)
    rs, ref = _summary(run, "run"), _summary(reference, "reference")
    if not isinstance(ref.get("solids"), list) or not all("file" in s for s in ref["solids"]):
        raise ConfigError(
            f"reference = {str(reference)!r}: not a folder of `reference --problem` "
            "(its summary.json lists no solid files)"
        )
    ref_solids = {s["name"]: s for s in ref["solids"]}
    names = [s.get("name") for s in rs["solids"]] if isinstance(rs.get("solids"), list) else [None]
    if names == [None] and len(ref_solids) == 1:
        pairs = [(None, next(iter(ref_solids)))]
    else:
        for name in names:
            if name not in ref_solids:
                raise ConfigError(
                    f"solid {name!r} of the run: not in the reference (its solids: "
                    f"{', '.join(map(repr, ref_solids)) or 'none'})"
                )
        missing = [n for n in ref_solids if n not in names]
        if missing:
            raise ConfigError(f"solid {missing[0]!r} of the reference: not in the run")
        pairs = [(n, n) for n in names]
    files = _run_files(run, names)
    out = []
    for run_name, ref_name in pairs:
        x, u = _read_run_solid(files[run_name])
        points, cells, values = _read_reference_solid(reference / ref_solids[ref_name]["file"])
        u_ref, inside = evaluate_p2(points, cells, values, x)
        if len(x) and inside.min() < OUTSIDE:
            i = int(np.argmin(inside))
            raise ConfigError(
                f"solid {ref_name!r}: the run's node ({x[i, 0]:g}, {x[i, 1]:g}) lies outside the "
                "reference solid (not the same geometry?)"
            )
        mag = np.linalg.norm(u, axis=1)
        umax = float(mag.max(initial=0.0))
        diff = np.abs(mag - np.linalg.norm(u_ref, axis=1))
        vec = np.linalg.norm(u - u_ref, axis=1)
        rel = (lambda d: float(d.max(initial=0.0)) / umax) if umax > 0 else (lambda d: None)
        out.append(
            {
                "name": ref_name,
                "max_rel": rel(diff),
                "max_rel_vector": rel(vec),
                "nodes": len(x),
                "max_displacement": umax,
            }
        )
    return {"run": str(run), "reference": str(reference), "solids": out}


# -- the command ----------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``python -m fsi_dlm compare``."""
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="results folder of a run")
    parser.add_argument(
        "reference_dir",
        type=Path,
        metavar="REFERENCE_DIR",
        help="results folder of `python -m fsi_dlm reference --problem ...`",
    )


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm compare``; returns the exit code."""
    comm = MPI.COMM_WORLD
    result = error = None
    if comm.rank == 0:
        try:
            result = compare(args.run_dir, args.reference_dir)
        except ConfigError as e:
            error = str(e)
    result, error = comm.bcast((result, error), root=0)
    if error is not None:
        raise ConfigError(error)
    atomic_write_json(Path(args.run_dir) / "compare.json", result, comm)
    if comm.rank == 0:
        for s in result["solids"]:
            rel = "undefined (zero displacement)" if s["max_rel"] is None else f"{s['max_rel']:.4e}"
            vec = "" if s["max_rel_vector"] is None else f" (vector {s['max_rel_vector']:.4e})"
            print(
                f"solid {s['name']}: max | |u| - |u_ref| | / max |u| = {rel}{vec} "
                f"over {s['nodes']} nodes, max |u| = {s['max_displacement']:.6e}"
            )
    return 0
