# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The Schur path of physical time (fsi_dlm.engine.schur) against the monolithic Krylov solves.

Reference: the same steps solved by the engine's other path, FGMRES on the
whole system preconditioned by a MUMPS factorisation (Krylov tolerance
1e-12, Newton's 1e-9): a different algorithm for the same discrete
equations, so the two must agree to the solvers' tolerances. Also: the path
gives up to the Krylov one when its columns of F^-1 would not fit, and
refactorises nothing but its fluid once.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.engine import schur
from fsi_dlm.engine.solver import DLMSolver

COMM = MPI.COMM_WORLD


def _run(steps: int, model: str = "neo-hookean", **kw) -> DLMSolver:
    p = Parameters(
        problem="shear-particle", fluid="24x12", radius=0.15, dt=0.1, solid_model=model, **kw
    )
    p.t_end = steps * p.dt
    s = DLMSolver(p.validate(), COMM)
    assert s.run().converged
    return s


def _fields(s: DLMSolver) -> dict[str, np.ndarray]:
    out = {}
    for name, f in (("u", s.u), ("ps", s.ps), ("v", s.v), ("p", s.p), ("lam", s.lam)):
        n = f.function_space.dofmap.index_map.size_local * f.function_space.dofmap.index_map_bs
        out[name] = f.x.array[:n].copy()
    return out


def _max(a: np.ndarray) -> float:
    return COMM.allreduce(float(np.max(np.abs(a), initial=0.0)), op=MPI.MAX)


@pytest.fixture(scope="module")
def krylov():
    """Both materials by the Krylov path (the Schur path switched off)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(schur, "eligible", lambda solver: False)
        return {m: _fields(_run(6, m)) for m in ("neo-hookean", "linear")}


@pytest.mark.parametrize("model", ["neo-hookean", "linear"])
def test_schur_equals_krylov(krylov, model):
    s = _run(6, model)
    assert s.schur is not None and s.krylov_iterations == 0
    assert s.factorisations == 1  # the fluid's, once
    got = _fields(s)
    for k, ref in krylov[model].items():
        err = _max(got[k] - ref) / _max(ref)
        assert err < 1e-9, (k, err)  # measured at most 4e-11 (the solid pressure)


def test_gives_up_to_krylov(krylov, monkeypatch):
    """Too few columns allowed: the first step hands over to the Krylov path."""
    monkeypatch.setattr(schur, "MAX_GREEN", 50)
    s = _run(6)
    assert s.schur is None and s.krylov_iterations > 0
    got = _fields(s)
    for k, ref in krylov["neo-hookean"].items():
        err = _max(got[k] - ref) / _max(ref)
        assert err < 1e-9, (k, err)  # from another start: measured at most 2.5e-10
