# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Particle diagnostics on deformed solid meshes, against displacements with known answers.

- ``u = 0``: the area and centroid are the assembled ``int 1`` and ``int x / area`` of the
  mesh; an ellipse's angle and ``D = (a - b) / (a + b)`` to ``O(h^2)`` (polygonal boundary).
- A rigid rotation by ``alpha``: area, centroid and ``D`` unchanged, ``theta`` turned by
  ``alpha`` (modulo ``pi``), to round-off.
- A uniform stretch ``diag(1 + e, 1 / (1 + e))`` of a disk: area unchanged, the ellipse
  of semi-axes ``r (1 + e)``, ``r / (1 + e)``.
- A rigid rotation velocity ``omega0 (-y, x)`` at the deformed nodes: ``omega = omega0``
  to round-off (any deformation: the Q1 interpolant of a linear field is exact).
- :class:`ParticleTracker` unwraps a particle turned by ``-0.4`` rad per step through
  several turns, and round-trips through ``as_dict`` (and JSON).

All the quantities are reduced over the processes: the tests pass on any number of ranks.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json
import math

import numpy as np
import pytest
from mpi4py import MPI

import ufl
from dolfinx import fem
from fsi_dlm.diagnostics.particles import ParticleState, ParticleTracker, measure
from fsi_dlm.geometry.shapes import Disk, Ellipse, Rectangle

COMM = MPI.COMM_WORLD
H = 0.0125
A, B, ANGLE = 0.15, 0.075, 0.3


def _space(shape):
    msh = shape.mesh(COMM).mesh
    return fem.functionspace(msh, ("Lagrange", 1, (2,)))


@pytest.fixture(scope="module")
def ellipse():
    return _space(Ellipse((0.0, 0.0), A, B, ANGLE, H))


@pytest.fixture(scope="module")
def disk():
    return _space(Disk((0.0, 0.0), 0.1, H))


def _set(W, fn, name="u"):
    """A function on ``W`` with the values ``fn(X)`` (``X``: ``(n, 2)`` node coordinates)."""
    f = fem.Function(W, name=name)
    X = W.tabulate_dof_coordinates()[:, :2]
    f.x.array[:] = np.asarray(fn(X)).reshape(-1)
    return f


def _assemble(W, integrand):
    x = ufl.SpatialCoordinate(W.mesh)
    form = fem.form(integrand(x) * ufl.dx(domain=W.mesh))
    return COMM.allreduce(fem.assemble_scalar(form), op=MPI.SUM)


def _rotation(alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[c, -s], [s, c]])


def _rigid(alpha):
    R = _rotation(alpha)
    return lambda X: X @ (R - np.eye(2)).T


def _mod_pi(d):
    """``d`` brought to ``(-pi/2, pi/2]``."""
    return d - math.pi * round(d / math.pi)


def _same_on_all_ranks(m):
    values = [*m["centroid"], m["area"], m["theta"], m["D"]]
    gathered = COMM.allgather(values)
    assert all(g == values for g in gathered)


def test_undeformed_area_centroid(ellipse, disk):
    for W in (ellipse, disk):
        m = measure(fem.Function(W))
        _same_on_all_ranks(m)
        area = _assemble(W, lambda x: 1.0)
        cx, cy = (_assemble(W, lambda x, i=i: x[i]) / area for i in range(2))
        assert m["area"] == pytest.approx(area, rel=1e-12)
        assert abs(m["centroid"][0] - cx) < 1e-12 and abs(m["centroid"][1] - cy) < 1e-12
        assert math.isnan(m["omega"])


def test_undeformed_ellipse_shape(ellipse):
    m = measure(fem.Function(ellipse))
    # observed (gmsh 4.x, h = 0.0125): area -2.2e-3 relative (14 h^2), D -6.4e-4 (4 h^2),
    # theta exact to round-off (the mesh is symmetric); all converge like h^2
    assert m["area"] == pytest.approx(math.pi * A * B, rel=25 * H**2)
    assert abs(m["theta"] - ANGLE) < H**2
    assert m["D"] == pytest.approx((A - B) / (A + B), abs=8 * H**2)


def test_undeformed_second_moments(ellipse):
    """``theta`` and ``D`` from the assembled second moments of the mesh."""
    m = measure(fem.Function(ellipse))
    c = m["centroid"]
    Mxx = _assemble(ellipse, lambda x: (x[0] - c[0]) ** 2)
    Mxy = _assemble(ellipse, lambda x: (x[0] - c[0]) * (x[1] - c[1]))
    Myy = _assemble(ellipse, lambda x: (x[1] - c[1]) ** 2)
    lam, vec = np.linalg.eigh(np.array([[Mxx, Mxy], [Mxy, Myy]]))
    assert abs(_mod_pi(m["theta"] - math.atan2(vec[1, 1], vec[0, 1]))) < 1e-10
    ratio = math.sqrt(lam[1] / lam[0])
    assert m["D"] == pytest.approx((ratio - 1) / (ratio + 1), rel=1e-10)


def test_rectangle_exact():
    """The engine's bar mesh (``create_rectangle``): a rectangle's moments are exact."""
    W = _space(Rectangle(((0.4, 0.3), (0.6, 0.7)), (3, 5)))
    m = measure(_set(W, _rigid(0.25)))
    c = _rotation(0.25) @ np.array([0.5, 0.5])
    assert m["area"] == pytest.approx(0.08, rel=1e-12)
    assert np.allclose(m["centroid"], c, rtol=0, atol=1e-12)
    assert m["theta"] == pytest.approx(math.pi / 2 + 0.25 - math.pi, abs=1e-12)
    assert m["D"] == pytest.approx(1 / 3, rel=1e-12)  # M eigenvalues: area w^2 / 12, L/B = 2


@pytest.mark.parametrize("alpha", [0.7, -2.0, math.pi / 2])
def test_rigid_rotation(ellipse, alpha):
    m0 = measure(fem.Function(ellipse))
    m = measure(_set(ellipse, _rigid(alpha)))
    _same_on_all_ranks(m)
    assert m["area"] == pytest.approx(m0["area"], rel=1e-12)
    c = _rotation(alpha) @ np.array(m0["centroid"])
    assert np.allclose(m["centroid"], c, rtol=0, atol=1e-12)
    assert abs(_mod_pi(m["theta"] - m0["theta"] - alpha)) < 1e-12
    assert -math.pi / 2 < m["theta"] <= math.pi / 2
    assert m["D"] == pytest.approx(m0["D"], rel=1e-12)


@pytest.mark.parametrize("e", [0.1, 0.3])
def test_uniform_stretch(disk, e):
    F = np.diag([1 + e, 1 / (1 + e)])
    m0 = measure(fem.Function(disk))
    m = measure(_set(disk, lambda X: X @ (F - np.eye(2)).T))
    assert m["area"] == pytest.approx(m0["area"], rel=1e-12)  # det F = 1
    L, Bs = 1 + e, 1 / (1 + e)
    assert m["D"] == pytest.approx((L - Bs) / (L + Bs), rel=H**2)
    assert abs(m["theta"]) < 1e-2


@pytest.mark.parametrize("shape", ["disk", "ellipse"])
def test_rotation_rate(request, shape):
    W = request.getfixturevalue(shape)
    omega0 = -1.7
    F = np.array([[1.2, 0.3], [-0.1, 0.9]])

    def deform(X):  # a smooth, nonuniform deformation
        return X @ (F - np.eye(2)).T + 0.5 * np.column_stack([X[:, 1] ** 2, X[:, 0] * X[:, 1]])

    u = _set(W, deform)
    x = W.tabulate_dof_coordinates()[:, :2] + u.x.array.reshape(-1, 2)
    v = fem.Function(W, name="v")
    v.x.array[:] = (omega0 * np.column_stack([-x[:, 1], x[:, 0]])).reshape(-1)
    m = measure(u, v)
    assert m["omega"] == pytest.approx(omega0, rel=1e-12)
    # a translation velocity does not turn; the sum of both turns as the rotation alone
    v.x.array[:] = np.tile([0.3, -0.2], x.shape[0])
    assert abs(measure(u, v)["omega"]) < 1e-12
    assert COMM.allgather(m["omega"]) == [m["omega"]] * COMM.size


def test_tracker_unwraps_and_round_trips(ellipse):
    tracker = ParticleTracker("particle")
    v = fem.Function(ellipse)
    steps, dalpha, dt = 25, -0.4, 0.1
    for n in range(steps + 1):
        state = tracker.record(n * dt, _set(ellipse, _rigid(n * dalpha)), v if n % 2 else None)
        assert isinstance(state, ParticleState)
    theta = np.array([s.theta for s in tracker.states])
    assert np.all(np.diff(theta) < 0)
    assert np.allclose(np.diff(theta), dalpha, atol=1e-12)
    assert theta[-1] < -2 * math.pi
    assert theta[-1] == pytest.approx(theta[0] + steps * dalpha, abs=1e-11)

    d = tracker.as_dict()
    assert d["name"] == "particle" and len(d["t"]) == steps + 1
    assert set(d) == {"name", "t", "centroid", "area", "theta", "D", "omega"}
    rows = tracker.csv_rows()
    assert list(rows[3]) == ["t", "x", "y", "area", "theta", "D", "omega"]
    assert rows[3]["theta"] == theta[3] and rows[3]["x"] == d["centroid"][3][0]
    assert math.isnan(rows[0]["omega"]) and rows[1]["omega"] == 0.0

    for back in (
        ParticleTracker.from_dict(d),
        ParticleTracker.from_dict(json.loads(json.dumps(d))),
    ):
        assert back.name == "particle"
        assert back.as_dict()["theta"] == d["theta"]
        assert json.dumps(back.csv_rows()) == json.dumps(rows)  # nan-aware, exact floats
        # resuming keeps unwrapping from the last angle
        state = back.record((steps + 1) * dt, _set(ellipse, _rigid((steps + 1) * dalpha)))
        assert state.theta == pytest.approx(theta[-1] + dalpha, abs=1e-11)


def test_refuses_other_spaces(ellipse):
    with pytest.raises(ValueError, match="vector Q1"):
        measure(fem.Function(fem.functionspace(ellipse.mesh, ("Lagrange", 1))))
    Q2 = fem.functionspace(ellipse.mesh, ("Lagrange", 2, (2,)))
    with pytest.raises(ValueError):
        measure(fem.Function(ellipse), fem.Function(Q2))
