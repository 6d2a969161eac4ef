# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Fixtures of the io tests, shared by their modules: solved states and their written fields.

Every rank solves and writes; the tests read the files back on rank 0.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split
import pytest

from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.io.fields import write_fields
from fsi_dlm.problems.parameters import Parameters
from tests.io.common import DEMOS, shared_dir


@pytest.fixture(scope="package")
def solver():
    """The paper's channel bar on F(20x20), S(2x10), solved steady."""
    s = DLMSolver(Parameters(fluid=(20, 20), solid=(2, 10), steady=True).validate())
    assert s.run().converged
    return s


@pytest.fixture(scope="package")
def written(solver, tmp_path_factory):
    """The folder :func:`write_fields` wrote the solved state to, and the paths it returned."""
    outdir = shared_dir(tmp_path_factory, "fields")
    return outdir, write_fields(solver, outdir)


@pytest.fixture(scope="package")
def two_bars():
    """The two-bar demo problem on F(16x16), solved steady."""
    p = Parameters(problem=str(DEMOS / "two_bars.py"), fluid=(16, 16), solid_h=0.1, steady=True)
    s = DLMSolver(p.validate())
    assert s.run().converged
    return s
