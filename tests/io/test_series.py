# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The time series of the fields: the steps it writes, its XDMF and VTK files.

Runs in serial and under ``mpirun -n 2`` (rank 0 reads the files).
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
import h5py
import pytest

from fsi_dlm.io.readback import read_h5_fields
from fsi_dlm.io.series import FieldSeries
from tests.io.common import ROOT, read_pvd, shared_dir


def test_series(solver, tmp_path_factory, tmp_path):
    """Steps 2, 4 and 6 of every 2nd: in the XDMF files and, one dataset a time, the VTK ones."""
    outdir = shared_dir(tmp_path_factory, "series")
    with pytest.raises(ValueError, match="every"):
        FieldSeries(solver, outdir, 0)
    with FieldSeries(solver, outdir, every=2) as series:
        assert [series.write(k) for k in (1, 2, 3, 4, 4)] == [False, True, False, True, False]
        series(solver, 6, 0.0)
    series.close()  # twice is fine
    if not ROOT:
        return
    dt = solver.params.dt
    f = read_h5_fields(outdir / "series_solid.h5", ["displacement"])
    assert f["geometry"].shape[0] == solver.solid_mesh.geometry.index_map().size_global
    with h5py.File(outdir / "series_fluid.h5", "r") as h:
        times = sorted(float(k.replace("_", ".", 1)) for k in h["Function/velocity"].keys())
    assert times == pytest.approx([2 * dt, 4 * dt, 6 * dt])
    with h5py.File(outdir / "series_solid.h5", "r") as h:
        assert len(h["Function/eps12"].keys()) == 3
    assert (outdir / "series_fluid.xdmf").read_text().count("<Time ") >= 3
    fluid = read_pvd(outdir / "series_fluid.pvd", tmp_path)
    assert [t for t, _ in fluid] == pytest.approx([2 * dt, 4 * dt, 6 * dt])
    for _, data in fluid:
        assert {"velocity", "pressure", "shear_rate"} <= set(data["point_data"])
    solid = read_pvd(outdir / "series_solid.pvd", tmp_path)
    assert len(solid) == 3 and "eps12" in solid[0][1]["cell_data"]
