# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Incompressible Hookean elasticity of the solid, eqs. (26)-(27).

``sigma_s = -p_s I + 2 mu eps(u_s)``, ``mu = E / 3`` (nu = 0.5). The forms are
written on the reference (undeformed) configuration of the bar: linearised
elasticity, as in the paper. The pseudo-time unknowns are increments; the
stress already accumulated enters the right-hand side as a prestress.
"""

import ufl

__all__ = [
    "NEO_HOOKEAN_DEGREE",
    "elasticity_blocks",
    "fluid_stress_on_solid",
    "neo_hookean_residual",
    "prestress",
    "strain",
    "strain_components",
]


def strain(u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """Infinitesimal strain ``eps(u) = sym(grad u)``."""
    return ufl.sym(ufl.grad(u))


def elasticity_blocks(
    W: ufl.FunctionSpace, R: ufl.FunctionSpace, mu: ufl.core.expr.Expr
) -> tuple[ufl.Form, ufl.Form, ufl.Form]:
    """The solid blocks ``K_s``, ``G_s`` and ``G_s^T``.

    Args:
        W: Solid displacement space (vector Q1).
        R: Solid pressure space (P0).
        mu: Shear modulus ``E / 3`` (a ``fem.Constant``).

    Returns:
        ``(a_uu, a_up, a_pu)``: ``2 mu eps(u):eps(w) dx``, ``-p div(w) dx`` and
        ``-q div(u) dx``.
    """
    u, w = ufl.TrialFunction(W), ufl.TestFunction(W)
    p, q = ufl.TrialFunction(R), ufl.TestFunction(R)
    a_uu = 2 * mu * ufl.inner(strain(u), strain(w)) * ufl.dx
    a_up = -p * ufl.div(w) * ufl.dx
    a_pu = -q * ufl.div(u) * ufl.dx
    return a_uu, a_up, a_pu


def prestress(
    u0: ufl.core.expr.Expr, p0: ufl.core.expr.Expr, W: ufl.FunctionSpace, mu: ufl.core.expr.Expr
) -> ufl.Form:
    """Right-hand side carrying the stress accumulated in the solid.

    Args:
        u0: Total displacement reached so far.
        p0: Total solid pressure reached so far.
        W: Solid displacement space (test functions).
        mu: Shear modulus.

    Returns:
        ``-(2 mu eps(u0):eps(w) - p0 div(w)) dx``: minus the internal force of
        the accumulated stress, so that ``K u_inc + ... = prestress`` makes the
        total state ``u0 + u_inc`` balance the multipliers.
    """
    w = ufl.TestFunction(W)
    return -(2 * mu * ufl.inner(strain(u0), strain(w)) - p0 * ufl.div(w)) * ufl.dx


def fluid_stress_on_solid(
    v: ufl.core.expr.Expr, p: ufl.core.expr.Expr, w: ufl.core.expr.Expr, eta: ufl.core.expr.Expr
) -> ufl.core.expr.Expr:
    """Integrand of the I and P blocks of eq. (29): minus the fluid stress work.

    ``-(sigma_f(v, p) : eps(w)) = p div(w) - 2 eta D(v) : eps(w)`` (eq. (26),
    the bracketed term). The fluid fields live on the fluid mesh and the test
    function on the solid mesh, so this integrand cannot be assembled by a
    single-mesh form: :mod:`fsi_dlm.fem.coupling` evaluates it at the solid's
    quadrature points. It is given here so that the physics is written once,
    and tests assemble it on a matching mesh to check the coupling.
    """
    return p * ufl.div(w) - 2 * eta * ufl.inner(strain(v), strain(w))


def strain_components(u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """``(eps11, eps22, eps12)`` of a displacement as a UFL vector."""
    e = strain(u)
    return ufl.as_vector([e[0, 0], e[1, 1], e[0, 1]])


#: Gauss rule of the neo-Hookean forms: 2 x 2 points on quadrilaterals. The constraint
#: ``int q (det F - 1)`` is then exact for Q1 displacements and P0 pressures (``det F``
#: of a bilinear map is linear in each reference coordinate), so each cell keeps its area.
NEO_HOOKEAN_DEGREE = 2


def neo_hookean_residual(
    u: ufl.core.expr.Expr,
    p: ufl.core.expr.Expr,
    w: ufl.core.expr.Expr,
    q: ufl.core.expr.Expr,
    mu: ufl.core.expr.Expr,
) -> tuple[ufl.Form, ufl.Form]:
    """Residuals of the incompressible neo-Hookean solid, total Lagrangian.

    First Piola-Kirchhoff stress ``P = mu (F - F^-T) - p J F^-T`` with
    ``F = I + grad u``, ``J = det F`` (the stored energy
    ``mu/2 (tr C - 2 - 2 ln J) - p (J - 1)``); at ``J = 1`` it is the
    ``mu (F - F^-T) - p F^-T`` of the incompressible material. Linearised at
    ``u = 0`` the two forms are :func:`elasticity_blocks` applied to ``u, p``
    (``2 mu eps(u):eps(w) - p div w`` and ``-q div u``): the paper's solid.

    Args:
        u: Total displacement (a Function on the undeformed mesh).
        p: Solid pressure (P0).
        w: Displacement test function.
        q: Pressure test function.
        mu: Shear modulus.

    Returns:
        ``(R_u, R_p)``: ``int P : grad w dX`` and ``-int q (J - 1) dX``.
    """
    d = len(u.ufl_shape) and u.ufl_shape[0]
    F = ufl.Identity(d) + ufl.grad(u)
    J = ufl.det(F)
    FinvT = ufl.inv(F).T
    P = mu * (F - FinvT) - p * J * FinvT
    dx = ufl.dx(metadata={"quadrature_degree": NEO_HOOKEAN_DEGREE})
    return ufl.inner(P, ufl.grad(w)) * dx, -q * (J - 1) * dx
