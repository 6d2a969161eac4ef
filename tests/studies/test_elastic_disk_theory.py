# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The exact 2D neo-Hookean disk in unbounded shear (fsi_dlm.studies.elastic_disk_theory).

Pure numpy, the same on every rank (serial and ``mpirun -n 2`` alike). The independent
references: the small-deformation limit of docs/particles-record.md (traction ``4 eta E . n`` on a
rigid cylinder: ``D = Ca`` at 45 degrees), Jeffery's (1922) 2D rotation rate of a rigid
ellipse, and the time integration of the general (tensorial, lab-frame) equations against
the hand-reduced steady state.
"""

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from fsi_dlm.studies import elastic_disk_theory as theory

CAS = (0.025, 0.05, 0.1, 0.2, 0.4)
SOFT_CSV = Path(__file__).resolve().parents[2] / "docs" / "figures" / "particle_soft.csv"


@pytest.mark.parametrize("lam", [0.0, 1.0])
@pytest.mark.parametrize("ca", [1e-3, 1e-2, 0.025, 0.05])
def test_small_ca_limit(ca, lam):
    """D / Ca = 1 - (1 + lam)^2 Ca^2 / 2 + O(Ca^4), theta = pi/4 - (1 + lam) Ca / 2 + O(Ca^3)."""
    s = theory.steady_state(ca, lam)
    d2, th1 = theory.small_ca(ca, lam)
    k = 1.0 + lam
    assert d2 == pytest.approx(ca * (1 - k * k * ca * ca / 2), rel=1e-15)
    assert th1 == pytest.approx(math.pi / 4 - k * ca / 2, rel=1e-15)
    assert abs(s.D_over_Ca - 1) <= k * k * ca * ca  # D = Ca to O(Ca^2) ...
    assert abs(s.D - d2) <= 2 * k**4 * ca**5  # ... and the Ca^3 term is the expansion's
    assert abs(s.theta - th1) <= k**3 * ca**3
    # the first-order tilt is there: theta is not within Ca^2 of 45 degrees
    assert math.pi / 4 - s.theta > 0.4 * k * ca


def test_elastic_closed_form():
    """lam = 0: D = Ca / sqrt(1 + Ca^2), tan 2 theta = 1 / Ca, omega = -(1 + D^2) / (2 - 2 D^2)."""
    for ca in CAS:
        s = theory.steady_state(ca, 0.0)
        assert s.D == pytest.approx(ca / math.sqrt(1 + ca * ca), rel=1e-14)
        assert math.tan(2 * s.theta) == pytest.approx(1 / ca, rel=1e-12)
        assert s.omega == pytest.approx(-0.5 * (1 + s.D**2) / (1 - s.D**2), rel=1e-12)
        assert s.omega == pytest.approx(-0.5 * (1 + 2 * ca * ca), rel=1e-12)
        # the bisection of the general case agrees with the closed form as lam -> 0
        g = theory.steady_state(ca, 1e-12)
        assert g.D == pytest.approx(s.D, rel=1e-9) and g.theta == pytest.approx(s.theta, rel=1e-9)


@pytest.mark.parametrize("lam", [0.0, 0.5, 1.0, 4.0])
def test_steady_state_solves_the_equations(lam):
    """The reduced steady state zeroes the full tensorial interface conditions; a perturbed one
    does not."""
    for ca in CAS:
        s = theory.steady_state(ca, lam)
        assert np.linalg.det(s.B) == pytest.approx(1.0, abs=1e-13)
        assert np.abs(theory.residual(s.B, s.L, ca, lam)).max() < 1e-12
        # L is the unique interior motion of that shape, and it keeps the shape
        assert np.allclose(theory.velocity_gradient(s.B, ca, lam), s.L, atol=1e-12)
        for dtheta in (1e-3, -1e-3):
            Q = np.array(
                [[math.cos(dtheta), -math.sin(dtheta)], [math.sin(dtheta), math.cos(dtheta)]]
            )
            B = Q @ s.B @ Q.T
            L = theory.velocity_gradient(B, ca, lam)
            assert np.abs(theory.residual(B, L, ca, lam)).max() > 1e-5  # not steady
        if lam == 1.0:
            assert s.omega == pytest.approx(-0.5, abs=1e-12)  # the far field's spin
    # the angle tilts towards the flow and D / Ca falls as Ca grows
    ss = [theory.steady_state(ca, lam) for ca in CAS]
    assert all(a.theta > b.theta and a.D_over_Ca > b.D_over_Ca for a, b in itertools.pairwise(ss))


@pytest.mark.parametrize(("ca", "lam"), [(0.1, 0.0), (0.4, 0.0), (0.1, 1.0), (0.4, 1.0)])
def test_transient_from_a_circle_reaches_the_steady_state(ca, lam):
    """RK4 on dB/dt = L(B) B + B L(B)^T, L from the lab-frame equations, from B = I."""
    t, B = theory.integrate(ca, lam, t_end=15.0, dt=0.05)
    s = theory.steady_state(ca, lam)
    D, theta = theory.shape(B[-1])
    assert D == pytest.approx(s.D, abs=1e-7)
    assert theta == pytest.approx(s.theta, abs=1e-7)
    assert np.abs(B[-1] - s.B).max() < 1e-6
    # a real transient: at t = Ca (in 1 / gamma) the disk is still short of its steady D
    i = int(np.searchsorted(t, ca))
    assert 0.1 * s.D < theory.shape(B[i])[0] < 0.9 * s.D


def test_rigid_limits():
    """A rigid ellipse turns at Jeffery's 2D rate; a rigid circle carries 4 eta E."""
    for a, b in ((1.0, 1.0), (2.0, 1.0), (5.0, 0.5)):
        for phi in np.linspace(-1.5, 1.5, 7):
            jeffery = -(a * a * math.sin(phi) ** 2 + b * b * math.cos(phi) ** 2) / (a * a + b * b)
            assert theory.rigid_ellipse_rate(a, b, phi) == pytest.approx(jeffery, rel=1e-12)
    # circle held rigid: D = E + S : D* = 0 with D* = -2 E (S halves traceless tensors), no
    # spin from Pi; the stress 2 eta (D - D*) is then 4 eta E
    S, P = theory.eshelby_tensors(1.0, 1.0)
    E = np.array([[0.3, 0.5], [0.5, -0.3]])
    assert np.allclose(E + np.einsum("ijkl,kl->ij", S, -2 * E), 0, atol=1e-15)
    assert np.allclose(np.einsum("ijkl,kl->ij", P, -2 * E), 0, atol=1e-15)
    # a very stiff disk in shear barely deforms and turns at -gamma / 2
    s = theory.steady_state(1e-6, 0.0)
    assert s.D == pytest.approx(1e-6, rel=1e-9) and s.omega == pytest.approx(-0.5, abs=1e-9)


def test_elongation_is_exactly_linear():
    """Planar elongation u = (x, -y): static ellipse along x with D = 2 Ca_e, any lam."""
    l_inf = np.diag([1.0, -1.0])
    for ca, lam in ((0.05, 0.0), (0.2, 1.0)):
        _, B = theory.integrate(ca, lam, t_end=12.0, dt=0.05, l_inf=l_inf)
        D, theta = theory.shape(B[-1])
        assert D == pytest.approx(2 * ca, abs=1e-8) and theta == pytest.approx(0.0, abs=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match=r"Ca = -0\.1"):
        theory.steady_state(-0.1)
    with pytest.raises(ValueError, match=r"lam = -1\.0"):
        theory.steady_state(0.1, -1.0)


def test_dlmfd_soft_disk_in_the_box_4x2_against_the_theory():
    """The study's Ca = 0.025 disk in the box 4x2 (docs/figures/particle_soft.csv) against the
    unbounded theory with the fluid's viscosity inside (lam = 1: the default sets keep the
    fictitious fluid's stress in the solid).

    Tolerances: D / Ca within 3 % (the walls raise it; the box 2x1 / 4x2 pair of the study,
    +8.6 % and +2.2 % over this theory, falls about fourfold per doubling, as (a / H)^2) and
    theta within 0.5 degree (the same pair gives -0.31 and -0.21 degree). The purely elastic
    theory (lam = 0) is 0.9 degree off: the data tell the two apart.
    """
    with SOFT_CSV.open() as f:
        rows = [r for r in csv.DictReader(f) if r["box"] == "4x2" and float(r["Ca"]) == 0.025]
    assert len(rows) == 1, f"{SOFT_CSV} has no single Ca = 0.025, box 4x2 row"
    d_over_ca, theta = float(rows[0]["D_over_Ca"]), float(rows[0]["theta_deg"])
    s = theory.steady_state(0.025, 1.0)
    assert abs(d_over_ca / s.D_over_Ca - 1) <= 0.03
    assert abs(theta - s.theta_deg) <= 0.5
    assert abs(theta - theory.steady_state(0.025, 0.0).theta_deg) > 0.5
