# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""XDMF/HDF5 files: a mesh with its functions (dolfinx), and a point cloud (by hand).

:func:`write_xdmf` writes one mesh (optionally at other node coordinates) and
its functions through dolfinx's ``XDMFFile``: nodal Lagrange functions of the
mesh geometry degree and cell-wise constants (DG0), each as a grid of its own
beside the mesh's. :func:`write_point_cloud` writes the multiplier points of a
solid (:func:`gather_multipliers`) as one XDMF ``Polyvertex`` grid with h5py,
since dolfinx writes no point meshes. :data:`UNITS` is the unit convention
that every HDF5 file of a results folder carries as its attribute ``units``.
"""

from pathlib import Path

from mpi4py import MPI

import numpy as np

import dolfinx.io
from fsi_dlm.io.output_fields import SolidParts, geometry_replaced

__all__ = ["UNITS", "MeshName", "gather_multipliers", "write_point_cloud", "write_xdmf"]

#: The unit convention, written into the HDF5 files as the attribute ``units``.
UNITS = (
    "nondimensional: lengths and displacement in channel-size units (height = 1 by default); "
    "pressure, stress, multipliers, dp, E, eta in one stress unit; velocity in length/time with "
    "time unit eta/stress; shear rate in 1/time; strain dimensionless"
)


class MeshName:
    """Give a mesh a name for the duration of a ``with`` block (the XDMF grid name)."""

    def __init__(self, msh, name: str):
        self.msh, self.name = msh, name

    def __enter__(self):
        self.old = self.msh.name
        self.msh.name = self.name
        return self.msh

    def __exit__(self, *exc):
        self.msh.name = self.old


def write_xdmf(comm, path: Path, msh, name: str, functions, t: float, geometry=None) -> None:
    """One XDMF/HDF5 pair: the mesh (optionally with other node coordinates) and functions.

    Args:
        comm: Communicator of the mesh.
        path: The ``.xdmf`` file (the ``.h5`` goes next to it).
        msh: The mesh.
        name: Grid name in the file (the mesh is renamed only while writing).
        functions: Functions to write (nodal Q1 or DG0 on ``msh``).
        t: Time stamp.
        geometry: Node coordinates to write instead of the mesh's (same
            layout as ``msh.geometry.x``); the mesh is left unchanged.
    """
    with MeshName(msh, name), dolfinx.io.XDMFFile(comm, str(path), "w") as xdmf:
        with geometry_replaced(msh, geometry):
            xdmf.write_mesh(msh)
        for f in functions:
            xdmf.write_function(f, t)


def gather_multipliers(body: SolidParts, comm: MPI.Comm) -> dict[str, np.ndarray] | None:
    """Multiplier points of one solid (global node, positions, value) on rank 0.

    Note:
        Collective.
    """
    W = body.W
    imap = W.dofmap.index_map
    own = np.flatnonzero(body.multipliers.mask[: imap.size_local])
    local = {
        "node": imap.local_to_global(own.astype(np.int32)).astype(np.int64),
        "x_ref": W.tabulate_dof_coordinates()[own, :2],
        "displacement": body.u.x.array.reshape(-1, 2)[own],
        "multiplier": body.lam.x.array.reshape(-1, 2)[own],
    }
    gathered = comm.gather(local, root=0)
    if comm.rank != 0:
        return None
    out = {k: np.concatenate([g[k] for g in gathered]) for k in local}
    order = np.argsort(out["node"])
    out = {k: v[order] for k, v in out.items()}
    out["x"] = out["x_ref"] + out["displacement"]
    return out


def _pad3(a: np.ndarray) -> np.ndarray:
    return np.hstack([a, np.zeros((a.shape[0], 1))])


def write_point_cloud(path: Path, data: dict[str, np.ndarray], t: float) -> None:
    """An XDMF ``Polyvertex`` grid (named as the file) with its HDF5 file, serially (rank 0)."""
    import h5py

    h5 = path.with_suffix(".h5")
    n = data["node"].size
    with h5py.File(h5, "w") as f:
        f["geometry"] = data["x"]
        f["multiplier"] = _pad3(data["multiplier"])
        f["displacement"] = _pad3(data["displacement"])
        f["x_ref"] = _pad3(data["x_ref"])
        f["node"] = data["node"]
        f.attrs["units"] = UNITS

    def item(name: str, dims: str, kind: str = "Float") -> str:
        return (
            f'<DataItem Dimensions="{dims}" NumberType="{kind}" Format="HDF">'
            f"{h5.name}:/{name}</DataItem>"
        )

    attrs = "".join(
        f'<Attribute Name="{a}" AttributeType="Vector" Center="Node">'
        f"{item(a, f'{n} 3')}</Attribute>"
        for a in ("multiplier", "displacement", "x_ref")
    )
    attrs += (
        '<Attribute Name="node" AttributeType="Scalar" Center="Node">'
        f"{item('node', str(n), 'Int')}</Attribute>"
    )
    xml = (
        '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
        f'<Grid Name="{path.stem}" GridType="Uniform">'
        f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>'
        f'<Geometry GeometryType="XY">{item("geometry", f"{n} 2")}</Geometry>'
        f'<Time Value="{t!r}"/>{attrs}</Grid></Domain></Xdmf>\n'
    )
    path.write_text(xml)
