# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
r"""Exact 2D theory of an incompressible neo-Hookean disk in unbounded simple shear.

The problem: a disk (a cylinder of circular cross-section) of an incompressible
neo-Hookean solid, shear modulus ``mu`` (Cauchy stress ``mu B - p I``, ``B = F F^T``),
optionally with a Kelvin-Voigt viscosity ``lam * eta`` (Cauchy stress
``mu B + 2 lam eta D - p I``), freely suspended in unbounded Stokes flow of viscosity
``eta`` whose far field is the simple shear ``u = (gamma y, 0)``; ``Ca = eta gamma / mu``.
Time is in units of ``1 / gamma`` (``eta = gamma = 1``, ``mu = 1 / Ca``).

Derivation (done here; the closed forms below were derived for this module and checked
by the tests, not copied):

1. *Homogeneous deformation is exact.* In 2D Stokes flow an elliptical inclusion with a
   uniform velocity gradient ``L`` and a uniform deviatoric stress inside is an exact
   solution (the incompressible, plane-strain case of Eshelby's equivalent inclusion:
   J. D. Eshelby, Proc. R. Soc. Lond. A 241, 1957, 376-396; for viscous inclusions the
   same construction gives G. B. Jeffery's rigid ellipse, Proc. R. Soc. Lond. A 102,
   1922, 161-179, and Bilby & Kolbuszewski's deformable one, Proc. R. Soc. Lond. A 355,
   1977, 335-353). A disk deformed homogeneously, ``x = F X``, is an ellipse whose shape
   tensor is ``B``: semi-axes ``R sqrt(b_1)``, ``R sqrt(b_2)`` (``b_i`` the eigenvalues of
   ``B``, ``b_1 b_2 = 1``), aspect ratio ``r = b_1`` and Taylor deformation
   ``D = (r - 1) / (r + 1)``. Its neo-Hookean stress is uniform, so the solution stays
   homogeneous for all time: ``dF/dt = L F``, ``dB/dt = L B + B L^T``.
2. *Equivalent inclusion.* With the matrix's viscosity in the ellipse and an
   eigen-rate ``D*`` there, the interior rate and spin are
   ``D = E + S : D*``, ``W = W_inf + Pi : D*`` (``E``, ``W_inf`` the far field's rate and
   spin) and the interior stress is ``2 eta (D - D*)`` (plus a pressure); traction and
   velocity are then continuous on the ellipse. The particle's own stress must equal it:
   ``mu dev B + 2 lam eta D = 2 eta (D - D*)``. The Eshelby tensors of an elliptic
   cylinder of semi-axes ``a`` (along the frame's first axis) and ``b``, for an
   incompressible matrix (plane strain, Poisson's ratio 1/2; T. Mura, *Micromechanics of
   Defects in Solids*, 2nd ed., 1987, section 11: the elliptic cylinder, and ``Pi`` from
   its ``I_1 = 4 pi b / (a + b)``, ``I_2 = 4 pi a / (a + b)``):
   ``S_1111 = (b^2 + 2ab) / (a+b)^2``, ``S_1122 = b^2 / (a+b)^2``,
   ``S_2222 = (a^2 + 2ab) / (a+b)^2``, ``S_2211 = a^2 / (a+b)^2``,
   ``S_1212 = (a^2 + b^2) / (2 (a+b)^2)``, and
   ``Pi_1212 = -Pi_2112 = (a - b) / (2 (a + b))``. On traceless tensors in the ellipse's
   frame ``S`` multiplies the normal part by ``s_n = 2ab / (a+b)^2`` and the shear part by
   ``s_s = (a^2 + b^2) / (a+b)^2``. Checks: a circle (``s_n = s_s = 1/2``) held rigid
   (``D = 0``) carries ``4 eta E``, the traction ``4 eta E . n`` quoted in
   docs/particles-record.md; a rigid ellipse (``mu -> infinity``) turns at Jeffery's 2D rate
   ``-gamma (a^2 sin^2 phi + b^2 cos^2 phi) / (a^2 + b^2)`` (:func:`rigid_ellipse_rate`).
   These three relations give ``L`` from ``B`` (:func:`velocity_gradient`): the ODE
   system of the transient (:func:`integrate`).
3. *Steady state.* ``B`` steady in the lab: ``L B + B L^T = 0``. In the ellipse's frame
   (``B = diag(r, 1/r)``, major axis at ``theta`` from the flow) this says
   ``D_11 = 0`` and ``L_12 = -r^2 L_21`` (tank-treading: the material runs round the
   fixed ellipse). The far field there is ``E_11 = (gamma/2) sin 2 theta``,
   ``E_12 = (gamma/2) cos 2 theta``, ``W_12 = gamma / 2``. The normal component of the
   three relations gives, for any ``lam``,

   ``sin 2 theta = D / Ca``;

   the shear component and the spin give ``cos 2 theta = g(D)`` with

   ``g(D) = D (1 + lam - (1 - lam) D^2) / (1 - D^2 + 2 lam D^2)``.

   *Purely elastic particle* (``lam = 0``, the model of T. Gao, H. H. Hu and P. Ponte
   Castañeda, J. Fluid Mech. 687, 2011, 209-237): ``g = D``, hence

   ``D = Ca / sqrt(1 + Ca^2)``, ``tan 2 theta = 1 / Ca``,

   and the interior's mean rotation rate is
   ``omega = -(gamma/2) (1 + D^2) / (1 - D^2) = -(gamma/2) (1 + 2 Ca^2)``.
   *Fluid viscosity inside* (``lam = 1``): ``g = 2D / (1 + D^2)``, ``omega = -gamma/2``.
   A general ``lam`` is solved by bisection on ``(D/Ca)^2 + g(D)^2 = 1``,
   ``0 < D <= Ca`` (one root there: checked on a fine grid for ``lam`` up to 10 and
   ``Ca`` up to 3). Small Ca: ``D = Ca - (1 + lam)^2 Ca^3 / 2 + O(Ca^5)``
   and ``theta = pi/4 - (1 + lam) Ca / 2 + O(Ca^3)`` (radians): ``D = Ca`` at 45 degrees
   in the limit whatever ``lam``, but the first-order tilt doubles from ``lam = 0`` to 1; the
   elongation analogue (``u = rate (x, -y)``) is static, ``D = 2 Ca_e`` exactly for
   ``Ca_e < 1/2``.

Assumptions: unbounded fluid (no walls, no other particles), Stokes flow (no inertia in
fluid or solid), an initially circular particle, an exactly incompressible 2D
neo-Hookean solid (optionally Kelvin-Voigt), no slip on the interface. The DLM/FD runs of
``shear-particle`` with the default sets ``B_V``/``D_V`` keep the fictitious fluid's
viscous stress inside the solid (the ``SV`` sets remove it): their particle is the
``lam = 1`` case; the ``SV`` sets model ``lam = 0`` (docs/particles-record.md, "Soft
disks in shear", compares both with runs).

We could not read Gao, Hu and Ponte Castañeda's paper (only its abstract, which states
that its 2D steady states have simple closed forms): the ``lam = 0`` formulas above are
our derivation of the same model (homogeneous deformation of an elliptical particle, as
their polarization method assumes), not a quotation.
"""

import dataclasses
import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "SteadyState",
    "eshelby_tensors",
    "integrate",
    "residual",
    "rigid_ellipse_rate",
    "shape",
    "small_ca",
    "steady_state",
    "velocity_gradient",
]

#: Far field of simple shear u = (gamma y, 0), gamma = 1: velocity gradient.
L_INF = np.array([[0.0, 1.0], [0.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class SteadyState:
    """The steady state of the disk (``eta = gamma = 1``).

    Attributes:
        Ca: Capillary number ``eta gamma / mu``.
        lam: Viscosity ratio of the particle's Kelvin-Voigt part (0: purely elastic).
        D: Taylor deformation ``(a - b) / (a + b)``.
        theta: Angle of the major axis from the flow direction (radians).
        aspect: ``a / b``.
        omega: Mean rotation rate of the interior, ``(L_21 - L_12) / 2``.
        B: Left Cauchy-Green tensor in the lab frame.
        L: Interior velocity gradient in the lab frame.
    """

    Ca: float
    lam: float
    D: float
    theta: float
    aspect: float
    omega: float
    B: npt.NDArray[np.float64]
    L: npt.NDArray[np.float64]

    @property
    def D_over_Ca(self) -> float:
        """``D / Ca``."""
        return self.D / self.Ca

    @property
    def theta_deg(self) -> float:
        """``theta`` in degrees."""
        return math.degrees(self.theta)


def _check(ca: float, lam: float) -> None:
    if not (ca > 0 and math.isfinite(ca)):
        raise ValueError(f"Ca = {ca!r}: must be a positive number")
    if not (lam >= 0 and math.isfinite(lam)):
        raise ValueError(f"lam = {lam!r}: must be a non-negative number")


def _rotation(theta: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def eshelby_tensors(a: float, b: float) -> tuple[npt.NDArray, npt.NDArray]:
    """Eshelby's ``S`` and ``Pi`` of an elliptic cylinder, incompressible matrix.

    Args:
        a: Semi-axis along the frame's first axis.
        b: Semi-axis along the second.

    Returns:
        ``(S, Pi)``, arrays ``[i, j, k, l]`` in the ellipse's frame (Mura 1987, plane strain
        with Poisson's ratio 1/2): ``D_ij = S_ijkl D*_kl``, ``W_ij = Pi_ijkl D*_kl``.
    """
    s2 = (a + b) ** 2
    S = np.zeros((2, 2, 2, 2))
    S[0, 0, 0, 0] = (b * b + 2 * a * b) / s2
    S[1, 1, 1, 1] = (a * a + 2 * a * b) / s2
    S[0, 0, 1, 1] = b * b / s2
    S[1, 1, 0, 0] = a * a / s2
    for i, j, k, l in ((0, 1, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1), (1, 0, 1, 0)):
        S[i, j, k, l] = (a * a + b * b) / (2 * s2)
    P = np.zeros((2, 2, 2, 2))
    pi = (a - b) / (2 * (a + b))
    P[0, 1, 0, 1] = P[0, 1, 1, 0] = pi
    P[1, 0, 0, 1] = P[1, 0, 1, 0] = -pi
    return S, P


def _lab_tensors(B: npt.NDArray) -> tuple[npt.NDArray, npt.NDArray]:
    """``S`` and ``Pi`` of the ellipse of shape tensor ``B``, in the lab frame."""
    w, Q = np.linalg.eigh(B)  # ascending: the major axis is Q[:, 1]
    Q = Q[:, ::-1]
    a, b = math.sqrt(w[1]), math.sqrt(w[0])
    S, P = eshelby_tensors(a, b)
    rot = "ia,jb,kc,ld,abcd->ijkl"
    return np.einsum(rot, Q, Q, Q, Q, S), np.einsum(rot, Q, Q, Q, Q, P)


def _dev(A: npt.NDArray) -> npt.NDArray:
    return A - 0.5 * np.trace(A) * np.eye(2)


def residual(
    B: npt.NDArray, L: npt.NDArray, ca: float, lam: float = 0.0, l_inf: npt.NDArray = L_INF
) -> npt.NDArray:
    """Residual of the interface conditions and of steadiness at ``(B, L)`` (lab frame).

    The eigen-rate is eliminated through the stress balance,
    ``D* = (1 - lam) D - dev(B) / (2 Ca)``; the rest, with ``S`` and ``Pi`` rotated to the
    lab, is ``D - E - S : D*``, ``W - W_inf - Pi : D*`` and ``L B + B L^T``.

    Args:
        B: Left Cauchy-Green tensor (``det B = 1``).
        L: Interior velocity gradient (traceless).
        ca: Capillary number.
        lam: Kelvin-Voigt viscosity ratio.
        l_inf: Far-field velocity gradient (default simple shear with ``gamma = 1``;
            ``mu = 1 / ca`` and ``eta = 1``, so ``diag(1, -1)`` makes ``ca`` the ``Ca_e`` of
            planar elongation at unit rate).

    Returns:
        ``[r_D11, r_D12, r_W12, (LB + BL^T)_11, _12, _22, tr L]``: all zero at the steady
        state.
    """
    S, P = _lab_tensors(B)
    D, W = 0.5 * (L + L.T), 0.5 * (L - L.T)
    Dstar = (1.0 - lam) * D - _dev(B) / (2.0 * ca)
    rD = D - 0.5 * (l_inf + l_inf.T) - np.einsum("ijkl,kl->ij", S, Dstar)
    rW = W - 0.5 * (l_inf - l_inf.T) - np.einsum("ijkl,kl->ij", P, Dstar)
    G = L @ B + B @ L.T
    return np.array([rD[0, 0], rD[0, 1], rW[0, 1], G[0, 0], G[0, 1], G[1, 1], np.trace(L)])


def velocity_gradient(
    B: npt.NDArray, ca: float, lam: float = 0.0, l_inf: npt.NDArray = L_INF
) -> npt.NDArray:
    """The interior velocity gradient ``L`` of the particle of shape ``B`` (lab frame).

    Solves the first three rows of :func:`residual` (affine in the traceless ``L``:
    unknowns ``D_11``, ``D_12``, ``W_12``) by one linear solve.
    """

    def rows(x: npt.NDArray) -> npt.NDArray:
        return residual(B, _L_of(x), ca, lam, l_inf)[:3]

    r0 = rows(np.zeros(3))
    A = np.column_stack([rows(e) - r0 for e in np.eye(3)])
    return _L_of(np.linalg.solve(A, -r0))


def _L_of(x: npt.NDArray) -> npt.NDArray:
    d11, d12, w12 = x
    return np.array([[d11, d12 + w12], [d12 - w12, -d11]])


def shape(B: npt.NDArray) -> tuple[float, float]:
    """``(D, theta)`` of the ellipse of shape tensor ``B`` (theta in ``(-pi/2, pi/2]``)."""
    w = np.linalg.eigvalsh(B)
    a, b = math.sqrt(w[1]), math.sqrt(w[0])
    theta = 0.5 * math.atan2(2.0 * B[0, 1], B[0, 0] - B[1, 1])
    return (a - b) / (a + b), theta


def _g(d: float, lam: float) -> float:
    """``cos 2 theta`` of the steady state as a function of its ``D``."""
    return d * (1.0 + lam - (1.0 - lam) * d * d) / (1.0 - d * d + 2.0 * lam * d * d)


def steady_state(ca: float, lam: float = 0.0) -> SteadyState:
    """The steady state at ``Ca`` (closed form for ``lam = 0``, bisection otherwise).

    Args:
        ca: Capillary number ``eta gamma / mu`` (> 0).
        lam: Kelvin-Voigt viscosity ratio (>= 0): 0 for the purely elastic particle,
            1 for the DLM/FD particle with the fictitious fluid's stress kept inside.

    Returns:
        The :class:`SteadyState`; ``B`` and ``L`` rebuilt from ``D`` and ``theta`` (and the
        tank-treading rate) so that :func:`residual` can check them.

    Raises:
        ValueError: ``ca`` not positive or ``lam`` negative.
    """
    _check(ca, lam)
    if lam == 0.0:
        d = ca / math.sqrt(1.0 + ca * ca)
    else:

        def f(x: float) -> float:
            return (x / ca) ** 2 + _g(x, lam) ** 2 - 1.0

        lo, hi = 0.0, min(ca, 1.0 - 1e-15)
        for _ in range(200):  # f(0) = -1 < 0 <= f(hi)
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
        d = 0.5 * (lo + hi)
    theta = 0.5 * math.atan2(min(d / ca, 1.0), _g(d, lam))
    r = (1.0 + d) / (1.0 - d)
    Q = _rotation(theta)
    B = Q @ np.diag([r, 1.0 / r]) @ Q.T
    # interior motion: D_12 from the shear balance, W_12 from tank-treading (frame of axes)
    s_s = (1.0 + d * d) / 2.0
    d12 = 0.5 * math.cos(2 * theta) / (1.0 - s_s * (1.0 - lam))
    w12 = d12 * (1.0 + d * d) / (2.0 * d) if d > 0 else 0.5
    L = Q @ _L_of(np.array([0.0, d12, w12])) @ Q.T
    return SteadyState(ca, lam, d, theta, r, -w12, B, L)


def small_ca(ca: float, lam: float = 0.0) -> tuple[float, float]:
    """The small-Ca expansion of the steady state.

    ``g(D) = (1 + lam) D + O(D^3)``, so ``(D / Ca)^2 = 1 - (1 + lam)^2 Ca^2 + O(Ca^4)`` and
    ``2 theta = pi/2 - (1 + lam) Ca + O(Ca^3)``.

    Returns:
        ``(D, theta)``: ``D = Ca - (1 + lam)^2 Ca^3 / 2`` (error ``O(Ca^5)``) and
        ``theta = pi/4 - (1 + lam) Ca / 2`` (error ``O(Ca^3)``).
    """
    return ca - 0.5 * (1.0 + lam) ** 2 * ca**3, 0.25 * math.pi - 0.5 * (1.0 + lam) * ca


def integrate(
    ca: float,
    lam: float = 0.0,
    t_end: float = 20.0,
    dt: float = 0.01,
    B0: npt.NDArray | None = None,
    l_inf: npt.NDArray = L_INF,
) -> tuple[npt.NDArray, npt.NDArray]:
    """The transient from a circle (or ``B0``): ``dB/dt = L(B) B + B L(B)^T`` by RK4.

    After each step ``B`` is scaled back to ``det B = 1`` (``tr L = 0`` keeps it so in the
    exact flow; without the scaling the start-up's truncation error would leave a slightly
    dilated ellipse, which is a fixed point too, since only ``dev B`` and the aspect ratio
    enter ``L``).

    Args:
        ca: Capillary number.
        lam: Kelvin-Voigt viscosity ratio.
        t_end: End time (units of ``1 / gamma``).
        dt: Time step.
        B0: Initial ``B`` (default the identity: the undeformed disk).
        l_inf: Far-field velocity gradient (default simple shear).

    Returns:
        ``(t, B)``: the times and the tensors, shape ``(n, 2, 2)``.
    """
    _check(ca, lam)

    def rhs(B: npt.NDArray) -> npt.NDArray:
        L = velocity_gradient(B, ca, lam, l_inf)
        return L @ B + B @ L.T

    n = max(1, round(t_end / dt))
    h = t_end / n
    B = np.eye(2) if B0 is None else np.array(B0, float)
    out = [B]
    for _ in range(n):
        k1 = rhs(B)
        k2 = rhs(B + 0.5 * h * k1)
        k3 = rhs(B + 0.5 * h * k2)
        k4 = rhs(B + h * k3)
        B = B + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        B = B / math.sqrt(np.linalg.det(B))  # det B = 1 exactly (RK4 keeps it only to O(h^5))
        out.append(B)
    return np.linspace(0.0, t_end, n + 1), np.array(out)


def rigid_ellipse_rate(a: float, b: float, phi: float) -> float:
    """Rotation rate of a rigid ellipse from the Eshelby relations (``D = 0``).

    Args:
        a: Semi-major axis.
        b: Semi-minor axis.
        phi: Angle of the major axis from the flow.

    Returns:
        ``-W_12`` of the interior: to be compared with Jeffery's
        ``-(a^2 sin^2 phi + b^2 cos^2 phi) / (a^2 + b^2)``.
    """
    Q = _rotation(phi)
    S, P = eshelby_tensors(a, b)
    rot = "ia,jb,kc,ld,abcd->ijkl"
    S, P = np.einsum(rot, Q, Q, Q, Q, S), np.einsum(rot, Q, Q, Q, Q, P)
    E = 0.5 * (L_INF + L_INF.T)
    # D = E + S : D* = 0 on traceless D*: unknowns (D*_11, D*_12)
    A = np.empty((2, 2))
    for col, Dst in enumerate((np.diag([1.0, -1.0]), np.array([[0.0, 1.0], [1.0, 0.0]]))):
        R = np.einsum("ijkl,kl->ij", S, Dst)
        A[:, col] = R[0, 0], R[0, 1]
    x = np.linalg.solve(A, [-E[0, 0], -E[0, 1]])
    Dst = np.array([[x[0], x[1]], [x[1], -x[0]]])
    W = 0.5 * (L_INF - L_INF.T) + np.einsum("ijkl,kl->ij", P, Dst)
    return float(-W[0, 1])
