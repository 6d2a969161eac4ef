# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Helpers of the io tests: a shared folder, gathering on rank 0, matching rows, reading files.

:func:`read_pvd` reads a VTK collection (``.pvd``, the files ParaView opens)
with meshio, a VTK reader, as one dataset per time.
"""

from pathlib import Path
from xml.etree import ElementTree

from mpi4py import MPI

import numpy as np

__all__ = [
    "COMM",
    "DEMOS",
    "ROOT",
    "gather",
    "local_cells",
    "match",
    "png_pixels",
    "read_pvd",
    "shared_dir",
]

COMM = MPI.COMM_WORLD
ROOT = COMM.rank == 0
DEMOS = Path(__file__).resolve().parents[2] / "demos"


def shared_dir(factory, name: str) -> Path:
    """A new temporary folder, rank 0's, the same on every rank."""
    return Path(COMM.bcast(str(factory.mktemp(name)) if ROOT else None, root=0))


def gather(*arrays):
    """Concatenate per-rank arrays on rank 0 (None elsewhere)."""
    got = COMM.gather(arrays, root=0)
    if not ROOT:
        return None
    return [np.concatenate([g[i] for g in got]) for i in range(len(arrays))]


def match(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orders ``ia, ib`` with ``a[ia] == b[ib]`` (coordinate rows, up to round-off)."""
    ka, kb = np.round(a, 10), np.round(b, 10)
    ia, ib = np.lexsort(ka.T[::-1]), np.lexsort(kb.T[::-1])
    assert np.allclose(a[ia], b[ib], atol=1e-12, rtol=0)
    return ia, ib


def local_cells(msh) -> np.ndarray:
    """The indices of a mesh's local cells, owned and ghost."""
    imap = msh.topology.index_map(msh.topology.dim)
    return np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)


def png_pixels(path: Path) -> np.ndarray:
    """The pixels of an RGB PNG file (Pillow), ``(height, width, 3)``."""
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG" and im.mode == "RGB"
        return np.asarray(im)


def _read_vtu(path: Path, scratch: Path):
    """One ``.vtu`` piece, read with meshio.

    dolfinx writes VTK file version 2.2 (VTK 9's: it changed the node order
    of higher-order hexahedra only), which meshio 5.3.5 refuses, reading
    versions 0.1 and 1.0 (meshio issue 1322); for these 2D cells the two
    versions are the same format, so a copy relabelled 1.0 is read.
    """
    import meshio

    text = path.read_text()
    assert 'version="2.2"' in text.partition("<UnstructuredGrid")[0]
    copy = scratch / path.name
    copy.write_text(text.replace('version="2.2"', 'version="1.0"', 1))
    return meshio.read(copy)


def read_pvd(pvd: Path, scratch: Path) -> list[tuple[float, dict]]:
    """The datasets of a ``.pvd`` collection, each time's pieces merged into one, with meshio.

    Args:
        pvd: The collection (it names a ``.pvtu`` per time, which names its
            ``.vtu`` pieces, one per process).
        scratch: A folder for relabelled copies of the pieces (:func:`_read_vtu`).

    Returns:
        Per time, ``(t, data)``: ``points`` ``(n, 3)`` (of all pieces),
        ``cell_type`` (meshio's name), ``cells`` ``(c, k)`` node indices of
        the owned cells (the ghost cells, ``vtkGhostType`` 1, left out),
        ``point_data`` (name -> ``(n,)`` or ``(n, m)``) and ``cell_data``
        (name -> per owned cell); VTK's bookkeeping arrays (``vtk*``) left out.
    """
    out = []
    for ds in ElementTree.parse(pvd).getroot().iter("DataSet"):
        pvtu = pvd.parent / ds.get("file")
        pieces = [
            pvtu.parent / p.get("Source") for p in ElementTree.parse(pvtu).getroot().iter("Piece")
        ]
        points, cells, point_data, cell_data, types = [], [], {}, {}, set()
        offset = 0
        for piece in pieces:
            m = _read_vtu(piece, scratch)
            assert len(m.cells) == 1, "one cell type"
            (block,) = m.cells
            types.add(block.type)
            owned = m.cell_data["vtkGhostType"][0] == 0
            points.append(m.points)
            cells.append(block.data[owned] + offset)
            offset += len(m.points)
            for name, values in m.point_data.items():
                if not name.startswith("vtk"):
                    point_data.setdefault(name, []).append(values)
            for name, (values,) in m.cell_data.items():
                if not name.startswith("vtk"):
                    cell_data.setdefault(name, []).append(values[owned])
        (cell_type,) = types
        data = {
            "points": np.concatenate(points),
            "cell_type": cell_type,
            "cells": np.concatenate(cells),
            "point_data": {k: np.concatenate(v) for k, v in point_data.items()},
            "cell_data": {k: np.concatenate(v) for k, v in cell_data.items()},
        }
        out.append((float(ds.get("timestep")), data))
    return out
