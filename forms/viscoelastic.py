# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Steady Oldroyd-B flow: DEVSS-G/SUPG residual forms (pure UFL).

The Oldroyd-B fluid (Oldroyd, Proc. R. Soc. Lond. A 200, 1950) has the stress
``sigma = -p I + 2 eta_s D(v) + tau``, ``D(v) = sym(grad v)``, with the polymer
stress ``tau = (eta_p / lambda) (c - I)`` given by the conformation ``c``,
whose upper-convected derivative satisfies ``c_nabla + (c - I) / lambda = 0``.
In terms of ``tau`` (steady flow) this is

    tau + lambda (v . grad(tau) - L tau - tau L^T) = 2 eta_p D(v),  L = grad v,

which stays regular at ``lambda = 0`` (then ``tau = 2 eta_p D(v)``: Stokes flow
of viscosity ``eta = eta_s + eta_p``). ``beta = eta_s / eta``.

Discretisation: DEVSS-G (Guenette and Fortin, JNNFM 60, 1995; in the
"-G" form of Liu, Bornside, Armstrong and Brown, JNNFM 77, 1998) with SUPG on
the constitutive equation (Brooks and Hughes, CMAME 32, 1982; Marchal and
Crochet, JNNFM 26, 1987). The unknowns are ``(v, p, tau, G)``: velocity,
pressure, polymer stress and a continuous interpolant ``G`` of ``grad v``
(P2-P1-P1-P1 on triangles in :mod:`fsi_dlm.reference.viscoelastic`). ``G`` replaces
``grad v`` in the constitutive equation, and the momentum equation carries the
DEVSS term ``alpha (2 D(v) - G - G^T)``, which vanishes with the consistency
error of ``G``. With ``alpha = eta_p`` (the default of the solver) and ``tau``
and ``G`` in the same space, ``lambda = 0`` gives ``tau = eta_p (G + G^T)``
exactly, the ``G`` terms cancel, and the discrete problem *is* the Taylor-Hood
Stokes problem of viscosity ``eta``.

Every function takes UFL expressions (``fem.Constant`` or numbers for the
parameters) and returns UFL expressions or forms; nothing here compiles or
assembles.
"""

import ufl

__all__ = [
    "constitutive_residual",
    "oldroyd_b_residual",
    "polymer_outflow_stress",
    "supg_parameter",
    "total_stress",
    "upper_convected",
]

#: Quadrature degree of every cell integral: exact for the polynomial parts (degree
#: <= 4 with P2 velocity and P1 stress and G); the SUPG weight is rational in ``v``.
QUADRATURE_DEGREE = 4


def _D(v: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    return ufl.sym(ufl.grad(v))


def upper_convected(
    tau: ufl.core.expr.Expr, v: ufl.core.expr.Expr, L: ufl.core.expr.Expr
) -> ufl.core.expr.Expr:
    """Steady upper-convected derivative ``v . grad(tau) - L tau - tau L^T``.

    Args:
        tau: Symmetric tensor field.
        v: Velocity.
        L: Velocity gradient ``L_ij = d v_i / d x_j`` (``grad v``, or its DEVSS-G
            interpolant ``G``).
    """
    return ufl.dot(ufl.grad(tau), v) - ufl.dot(L, tau) - ufl.dot(tau, L.T)


def constitutive_residual(
    tau: ufl.core.expr.Expr,
    v: ufl.core.expr.Expr,
    L: ufl.core.expr.Expr,
    lam: ufl.core.expr.Expr,
    eta_p: ufl.core.expr.Expr,
) -> ufl.core.expr.Expr:
    """Strong residual of the steady Oldroyd-B equation in ``tau``.

    Returns:
        ``tau + lam (v . grad(tau) - L tau - tau L^T) - eta_p (L + L^T)``.
    """
    return tau + lam * upper_convected(tau, v, L) - eta_p * (L + L.T)


def supg_parameter(
    v: ufl.core.expr.Expr, lam: ufl.core.expr.Expr, h: ufl.core.expr.Expr
) -> ufl.core.expr.Expr:
    """SUPG weight ``k`` of the test function ``S + k v . grad(S)``.

    ``k = lam h / (h + 2 lam |v|)``: ``h / (2 |v|)`` (Brooks and Hughes) where
    advection dominates (``lam |v| >> h``), ``lam`` where the relaxation term does,
    and 0 at ``lam = 0``. ``|v|`` is regularised (``|v|^2 + 1e-12``) so that the
    Jacobian exists at ``v = 0``.

    Args:
        v: Velocity.
        lam: Relaxation time.
        h: Cell size (``ufl.CellDiameter``).
    """
    speed = ufl.sqrt(ufl.dot(v, v) + 1e-12)
    return lam * h / (h + 2 * lam * speed)


def polymer_outflow_stress(
    v: ufl.core.expr.Expr,
    tau: ufl.core.expr.Expr,
    G: ufl.core.expr.Expr,
    alpha: ufl.core.expr.Expr,
) -> ufl.core.expr.Expr:
    """Polymer and DEVSS stress ``tau + alpha (2 D(v) - G - G^T)``.

    Removed from the natural condition of an open outlet
    (:func:`oldroyd_b_residual`), which then reads ``n . (-p I + 2 eta_s D(v)) n =
    0``: the stress of fully developed (x-independent) flow leaves freely.
    """
    return tau + alpha * (2 * _D(v) - G - G.T)


def total_stress(
    v: ufl.core.expr.Expr,
    p: ufl.core.expr.Expr,
    tau: ufl.core.expr.Expr,
    eta_s: ufl.core.expr.Expr,
) -> ufl.core.expr.Expr:
    """Cauchy stress ``-p I + 2 eta_s D(v) + tau``."""
    return -p * ufl.Identity(len(v)) + 2 * eta_s * _D(v) + tau


def oldroyd_b_residual(
    u: tuple[ufl.core.expr.Expr, ...],
    tests: tuple[ufl.core.expr.Expr, ...],
    eta_s: ufl.core.expr.Expr,
    eta_p: ufl.core.expr.Expr,
    lam: ufl.core.expr.Expr,
    alpha: ufl.core.expr.Expr,
    ds_outlet: ufl.Measure | None = None,
    h: ufl.core.expr.Expr | None = None,
) -> ufl.Form:
    """Residual ``F(u; tests)`` of steady DEVSS-G/SUPG Oldroyd-B flow (no body force).

    Momentum (the total stress, so that traction is the natural condition on
    every boundary but the outlet)::

        (2 (eta_s + alpha) D(v) - alpha (G + G^T) + tau, grad w) - (p, div w)
            - <(tau + alpha (2 D(v) - G - G^T)) n, w>_outlet

    continuity ``-(q, div v)``, constitutive equation with SUPG::

        (tau + lam (v . grad(tau) - G tau - tau G^T) - eta_p (G + G^T), S + k v . grad S)

    and the DEVSS-G interpolation ``(G - grad v, H)``.

    Args:
        u: ``(v, p, tau, G)``: velocity, pressure, polymer stress (symmetric) and
            velocity-gradient interpolant.
        tests: ``(w, q, S, H)``, the matching test functions.
        eta_s: Solvent viscosity.
        eta_p: Polymer viscosity.
        lam: Relaxation time (0: Stokes flow of viscosity ``eta_s + eta_p``).
        alpha: DEVSS stabilisation viscosity (``eta_p`` in the solver).
        ds_outlet: Facet measure of the open outlet, or None for no open boundary.
        h: Cell size of the SUPG weight (default ``ufl.CellDiameter``, which UFL
            computes on affine cells only; give a cell-wise function on curved ones).

    Returns:
        The residual form (linear in ``tests``); its Gateaux derivative
        (``ufl.derivative``) is the exact Newton Jacobian.
    """
    v, p, tau, G = u
    w, q, S, H = tests
    dx = ufl.dx(metadata={"quadrature_degree": QUADRATURE_DEGREE})
    domain = ufl.domain.extract_unique_domain(v)
    h = ufl.CellDiameter(domain) if h is None else h
    k = supg_parameter(v, lam, h)
    stress = 2 * (eta_s + alpha) * _D(v) - alpha * (G + G.T) + tau
    F = ufl.inner(stress, ufl.grad(w)) * dx - p * ufl.div(w) * dx - q * ufl.div(v) * dx
    F += (
        ufl.inner(constitutive_residual(tau, v, G, lam, eta_p), S + k * ufl.dot(ufl.grad(S), v))
        * dx
    )
    F += ufl.inner(G - ufl.grad(v), H) * dx
    if ds_outlet is not None:
        n = ufl.FacetNormal(domain)
        F -= ufl.inner(ufl.dot(polymer_outflow_stress(v, tau, G, alpha), n), w) * ds_outlet
    return F
