# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Checks of a problem before anything is computed or written.

- :func:`check_memory`: an estimate of the memory a fluid mesh needs, against
  what this machine has (a mesh too large is refused at once, not after a
  long wait and a ``MemoryError``);
- :func:`check_setup`: solids outside the fluid domain, or overlapping.
"""

import os
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError

__all__ = ["BYTES_PER_UNKNOWN", "check_memory", "check_setup", "estimate_unknowns"]


#: Peak memory per unknown of a run, measured: F(400x400)/S(40x200), 1,804,166 unknowns,
#: steady, peak 7.6 GB (benchmarks/README.md): 4.2 kB; with a margin for MUMPS' work space.
BYTES_PER_UNKNOWN = 5.0e3


def estimate_unknowns(cells: Sequence[int]) -> int:
    """Unknowns of the Q2-P1disc fluid on an ``nx x ny`` (x nz) quadrilateral (hexahedral) grid."""
    nodes = int(np.prod([2 * n + 1 for n in cells]))
    return len(cells) * nodes + (len(cells) + 1) * int(np.prod(cells))


def available_memory() -> int:
    """Bytes of memory this machine has available (``MemAvailable``, else the physical size)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def check_memory(unknowns: int, what: str) -> None:
    """Refuse, before building anything, a problem that cannot fit in this machine's memory.

    Raises:
        ConfigError: With the estimate and what the machine has.
    """
    need = unknowns * BYTES_PER_UNKNOWN
    have = available_memory()
    if need > have:
        raise ConfigError(
            f"{what}: about {unknowns:.3g} unknowns need an estimated {need / 1e9:.3g} GB "
            f"({BYTES_PER_UNKNOWN / 1e3:.0f} kB per unknown, measured), more than the "
            f"{have / 1e9:.3g} GB this machine has available; use a coarser mesh"
        )


def _gather_points(msh: dmesh.Mesh, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.concatenate(msh.comm.allgather(np.ascontiguousarray(points)), axis=0)


def _cell_midpoints(msh: dmesh.Mesh) -> npt.NDArray[np.float64]:
    tdim = msh.topology.dim
    n = msh.topology.index_map(tdim).size_local
    nodes = msh.geometry.x[msh.geometry.dofmaps[0][:n]]
    return _gather_points(msh, nodes.mean(axis=1))


def _inside(msh: dmesh.Mesh, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Which of the (replicated) points lie in some cell of ``msh`` (on any process)."""
    from dolfinx import geometry

    tdim = msh.topology.dim
    n = msh.topology.index_map(tdim).size_local
    tree = geometry.bb_tree(msh, tdim, entities=np.arange(n, dtype=np.int32), padding=0.0)
    x = np.zeros((points.shape[0], 3))
    x[:, : points.shape[1]] = points[:, : min(3, points.shape[1])]
    cells = geometry.compute_colliding_cells(msh, geometry.compute_collisions_points(tree, x), x)
    found = (np.diff(cells.offsets) > 0).astype(np.int8)
    msh.comm.Allreduce(MPI.IN_PLACE, found, op=MPI.MAX)
    return found.astype(bool)


def check_setup(setup, wrap=None) -> None:
    """Refuse solids outside the fluid domain and solids that overlap each other.

    A solid's nodes must all lie in the fluid mesh (on its boundary is
    allowed: a bar standing on the wall), or their periodic images with
    ``wrap`` (a map of points ``(n, gdim)`` to their images in a periodic
    domain); two solids overlap when a cell midpoint of one lies in the other.

    Raises:
        ConfigError: Naming the solid(s) and a point.

    Note:
        Collective.
    """
    fm = setup.fluid.mesh
    names = [s.name for s in setup.solids]
    if len(set(names)) != len(names):
        raise ConfigError(f"solids: two solids share a name ({', '.join(names)})")
    for s in setup.solids:
        n = s.mesh.geometry.index_map().size_local
        x = _gather_points(s.mesh, s.mesh.geometry.x[:n])
        out = ~_inside(fm, x if wrap is None else wrap(x))
        if out.any():
            pt = tuple(round(float(c), 6) for c in x[np.flatnonzero(out)[0], :2])
            raise ConfigError(
                f"solid {s.name!r}: node {pt} lies outside the fluid domain "
                f"({int(out.sum())} of its {x.shape[0]} nodes do)"
            )
    for i, a in enumerate(setup.solids):
        for b in setup.solids[i + 1 :]:
            for p, q in ((a, b), (b, a)):
                mids = _cell_midpoints(p.mesh)
                hit = _inside(q.mesh, mids)
                if hit.any():
                    pt = tuple(round(float(c), 6) for c in mids[np.flatnonzero(hit)[0], :2])
                    raise ConfigError(
                        f"solids {a.name!r} and {b.name!r} overlap (at {pt}); move them apart"
                    )
