# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Reading a results folder's field files back: ``read_h5_fields``.

The HDF5 files of the XDMF output (:func:`fsi_dlm.io.fields.write_fields`)
hold the mesh and every field as plain datasets; the picture
(:mod:`fsi_dlm.io.picture`), the studies and the comparison with a reference
read them with h5py, on one rank.
"""

from pathlib import Path

import numpy as np

__all__ = ["read_h5_fields"]


def _time_key(group) -> str:
    """The last time stamp of a ``/Function/<name>`` group (keys like ``0_5``)."""
    return max(group.keys(), key=lambda k: float(k.replace("_", ".", 1)))


def read_h5_fields(path: Path, names: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read a dolfinx XDMF's HDF5 file: geometry, topology and the last time of each field.

    The layout dolfinx 0.11 writes: ``/Mesh/<grid>/geometry`` (nodes, 2),
    ``/Mesh/<grid>/topology`` (cells, 4 or 3; the nodes of each
    quadrilateral or triangle in cyclic order, indices into the geometry), ``/Function/<name>/<t>``
    (nodes, 1 or 3: vectors padded to 3 components; or cells, 1 for DG0).
    Serial (h5py), call it on one rank.

    Args:
        path: The ``.h5`` file.
        names: Fields to read (default: all).

    Returns:
        ``geometry``, ``topology``, the fields by name (scalars flattened,
        vectors cut to 2 components) and the file attributes under ``attrs``.
    """
    import h5py

    out: dict = {}
    with h5py.File(path, "r") as f:
        (grid,) = f["Mesh"].keys()
        out["geometry"] = f[f"Mesh/{grid}/geometry"][:, :2]
        out["topology"] = f[f"Mesh/{grid}/topology"][:]
        for name in names if names is not None else f["Function"].keys():
            g = f[f"Function/{name}"]
            a = g[_time_key(g)][:]
            out[name] = a[:, 0] if a.shape[1] == 1 else a[:, :2]
        out["attrs"] = dict(f.attrs)
    return out
