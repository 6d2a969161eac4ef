# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The engine on setups that are not the paper's: exact solutions of the boundary conditions.

- A uniform flow (every wall moving at ``(U, 0)``, free outflow) carries a
  free solid along: ``v = (U, 0)`` everywhere, each pseudo-time increment is
  ``U dt``, the multipliers vanish. This checks the lifting of nonzero
  prescribed velocities through the fluid blocks and the coupling rows.
- A body force ``f = (dp / L, 0)`` with free ends is the pressure drop
  ``dp`` in another gauge (``p_A = p_B + dp (1 - x / L)``, linear, in the
  pressure space): for the V sets, whose solid rows do not see the fluid
  pressure, the displacement is the same to round-off.
- A closed box (velocity on every part): the pressure's constant is fixed
  by a zero-mean constraint; a rigidly moving box carries a free solid, a
  sheared one turns it clockwise; a prescribed net flux is refused.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.errors import ConfigError
from fsi_dlm.spec.conditions import Boundary, Free, NoSlip, Pressure, Velocity
from fsi_dlm.spec.problem import Setup, Solid, rectangle_fluid
from fsi_dlm.geometry.shapes import Rectangle
from fsi_dlm.engine.solver import DLMSolver

COMM = MPI.COMM_WORLD
U, DT = 0.3, 1e-3


def _near(a: float):
    return lambda x: np.isclose(x[0], a)


def _walls(x):
    return np.isclose(x[1], 0.0) | np.isclose(x[1], 1.0)


def _bar(pinned: str | None, distributed: bool = True) -> Solid:
    m = Rectangle(((0.4, 0.3), (0.6, 0.7)), (2, 4), name="block").mesh(COMM)
    return Solid(
        "block", m.mesh, 1e3, m.facet_tags, m.parts, pinned=pinned, distributed=distributed
    )


@pytest.mark.parametrize("distributed", [True, False])
def test_uniform_flow_carries_a_free_solid(distributed):
    fluid = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (10, 10),
        [
            Boundary("inlet", Velocity((U, 0.0)), _near(0.0)),
            Boundary("walls", Velocity(lambda x: np.vstack([U + 0 * x[0], 0 * x[0]])), _walls),
            Boundary("outlet", Free(), _near(1.0)),
        ],
    )
    s = DLMSolver(Parameters(dt=DT).validate(), COMM, setup=Setup(fluid, [_bar(None, distributed)]))
    s.update_coupling()
    s.solve(steady=False)
    v = s.v.x.array.reshape(-1, 2)
    assert np.max(np.abs(v[:, 0] - U)) < 1e-10 and np.max(np.abs(v[:, 1])) < 1e-10
    du = s.solids[0].du.x.array.reshape(-1, 2)
    assert np.max(np.abs(du[:, 0] - U * DT)) < 1e-12 and np.max(np.abs(du[:, 1])) < 1e-12
    assert np.max(np.abs(s.lam.x.array)) < 1e-8


def _channel(drive: str) -> Setup:
    dp = 2.0
    inlet = Pressure(dp) if drive == "pressure" else Free()
    fluid = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (16, 16),
        [
            Boundary("inlet", inlet, _near(0.0)),
            Boundary("outlet", Free(), _near(1.0)),
            Boundary("wall", NoSlip(), _walls),
        ],
        body_force=None if drive == "pressure" else (dp / 1.0, 0.0),
    )
    m = Rectangle(((0.375, 0.0), (0.625, 0.5)), (2, 8), name="bar").mesh(COMM)
    return Setup(fluid, [Solid("bar", m.mesh, 1e4, m.facet_tags, m.parts, pinned="base")])


@pytest.mark.parametrize("set_", ["D_V", "B_V"])
def test_body_force_is_a_pressure_drop_in_another_gauge(set_):
    out = []
    for drive in ("pressure", "body"):
        s = DLMSolver(Parameters(set=set_, steady=True).validate(), COMM, setup=_channel(drive))
        r = s.run()
        assert r.converged, r.reason
        out.append(s.u.x.array.copy())
    scale = np.max(np.abs(out[0]))
    assert COMM.allreduce(scale, op=MPI.MAX) > 1e-6  # the bar moves
    err = COMM.allreduce(np.max(np.abs(out[0] - out[1]), initial=0.0), op=MPI.MAX)
    assert err < 1e-9 * COMM.allreduce(scale, op=MPI.MAX)


def _box(top: float, bottom: float, n: int = 12):
    """The unit box: walls y = 0, 1 moving at (bottom, 0), (top, 0); sides with Couette's."""
    return rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (n, n),
        [
            Boundary("bottom", Velocity((bottom, 0.0)), lambda x: np.isclose(x[1], 0.0)),
            Boundary("top", Velocity((top, 0.0)), lambda x: np.isclose(x[1], 1.0)),
            Boundary(
                "sides",
                Velocity(lambda x: np.vstack([bottom + (top - bottom) * x[1], 0 * x[0]])),
                lambda x: np.isclose(x[0], 0.0) | np.isclose(x[0], 1.0),
            ),
        ],
    )


def test_closed_box_couette_with_zero_mean_pressure():
    """Velocity on the whole boundary: the pressure's constant is fixed by its zero mean.

    The box's walls all move at (U, 0): v = (U, 0), p = 0, and the free solid is carried along.
    """
    s = DLMSolver(Parameters(dt=DT).validate(), COMM, setup=Setup(_box(U, U), [_bar(None)]))
    s.update_coupling()
    s.solve(steady=False)
    v = s.v.x.array.reshape(-1, 2)
    assert np.max(np.abs(v[:, 0] - U)) < 1e-10 and np.max(np.abs(v[:, 1])) < 1e-10
    assert np.max(np.abs(s.p.x.array), initial=0.0) < 1e-8
    du = s.solids[0].du.x.array.reshape(-1, 2)
    assert np.max(np.abs(du[:, 0] - U * DT)) < 1e-12


def test_closed_box_shear_turns_a_free_solid():
    """A free (stiff) square at the centre of a box sheared by its boundary: u = (y - 1/2, 0)
    on every side.

    Exact: the boundary velocity is a rigid rotation at -1/2 plus a pure strain; the box and
    the square are both invariant under quarter turns, which reverse the strain, so the strain
    exerts no torque and the torque-free square turns with the rotation, at exactly -1/2; by
    the same symmetry its centre stays at rest."""
    m = Rectangle(((0.35, 0.35), (0.65, 0.65)), (3, 3), name="square").mesh(COMM)
    square = Solid("square", m.mesh, 1e7, m.facet_tags, m.parts)  # rigid within a step
    s = DLMSolver(Parameters(dt=DT).validate(), COMM, setup=Setup(_box(0.5, -0.5), [square]))
    s.update_coupling()
    s.solve(steady=False)
    b = s.solids[0]
    n = b.W.dofmap.index_map.size_local
    x = b.W.tabulate_dof_coordinates()[:n, :2] - np.array([0.5, 0.5])
    du = b.du.x.array.reshape(-1, 2)[:n]
    # rotation rate from the increments: omega ~ (x du_y - y du_x) / |x|^2, averaged
    num = COMM.allreduce(float(np.sum(x[:, 0] * du[:, 1] - x[:, 1] * du[:, 0])), op=MPI.SUM)
    den = COMM.allreduce(float(np.sum(x[:, 0] ** 2 + x[:, 1] ** 2)), op=MPI.SUM)
    omega = num / den / DT
    assert omega == pytest.approx(-0.5, abs=1e-8)
    for k in (0, 1):
        mean = COMM.allreduce(float(np.sum(du[:, k])), op=MPI.SUM) / COMM.allreduce(n, op=MPI.SUM)
        assert abs(mean) < 1e-12


def test_closed_box_with_net_flux_refused():
    fluid = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (4, 4),
        [Boundary("all", Velocity((0.0, 1.0)), lambda x: np.ones(x.shape[1], dtype=bool))],
    )
    fluid.boundaries[0] = Boundary(
        "all",
        Velocity(lambda x: np.vstack([0 * x[0], x[1]])),
        fluid.boundaries[0].marker,
        fluid.boundaries[0].tag,
    )
    with pytest.raises(ConfigError, match="net flux"):
        DLMSolver(Parameters().validate(), COMM, setup=Setup(fluid, [_bar("base")]))
