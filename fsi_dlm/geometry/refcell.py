# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The multilinear reference-cell map of degree-1 quadrilaterals and hexahedra.

A cell of dimension ``d`` (2 or 3) is the image of the unit square or cube
under ``x(X) = sum_a N_a(X) x_a``, with the tensor-product (Q1 / trilinear)
shape functions ``N_a`` of its ``2^d`` geometry nodes ``x_a``. The node order is
basix's, which is dolfinx's geometry dofmap order: vertex ``a`` sits at the
reference point whose coordinate ``k`` is bit ``k`` of ``a`` ((0,0), (1,0),
(0,1), (1,1) for a quadrilateral; likewise for a hexahedron). The map is
affine only on parallelograms (parallelepipeds); :func:`reference_coordinates`
inverts it on any cell with Newton's method. Everything is vectorised over a
stack of ``n`` (cell, point) pairs.
"""

import numpy as np
import numpy.typing as npt

from dolfinx import fem
from dolfinx import mesh as dmesh

__all__ = [
    "cell_nodes",
    "forward",
    "inside",
    "jacobian",
    "pull_back",
    "reference_coordinates",
    "shape_functions",
    "solve",
    "tabulate_at",
]


def cell_nodes(msh: dmesh.Mesh, cells: npt.NDArray[np.int32]) -> npt.NDArray[np.float64]:
    """Geometry node coordinates ``(n, 2^d, d)`` of cells of a degree-1 quad or hex mesh.

    Raises:
        NotImplementedError: For another cell type, a higher-degree geometry, or a
            geometric dimension other than the topological one.
    """
    tdim = msh.topology.dim
    cell = msh.topology.cell_type
    if (
        msh.geometry.cmaps[0].degree != 1
        or cell not in (dmesh.CellType.quadrilateral, dmesh.CellType.hexahedron)
        or msh.geometry.dim != tdim
    ):
        raise NotImplementedError(
            f"coupling supports degree-1 quadrilateral (2D) and hexahedral (3D) meshes only, "
            f"not {cell.name} of degree {msh.geometry.cmaps[0].degree} in {msh.geometry.dim}D"
        )
    return msh.geometry.x[msh.geometry.dofmaps[0][cells]][:, :, :tdim]


_DF = np.array([[-1.0, 1.0]])  # derivatives of the 1D factors (1 - X_k, X_k)


def _outer(factors: list[npt.NDArray]) -> npt.NDArray:
    """Tensor product ``(n, 2^d)`` of ``d`` factors ``(n or 1, 2)`` (factor ``k``: bit ``k``)."""
    out = factors[0]
    for g in factors[1:]:
        out = g[:, :, None] * out[:, None, :]
        out = out.reshape(out.shape[0], 2 * out.shape[2])
    return out


def shape_functions(X: npt.NDArray[np.float64]) -> tuple[npt.NDArray, npt.NDArray]:
    """Multilinear shape functions ``(n, 2^d)`` and reference gradients ``(n, 2^d, d)``.

    Args:
        X: Reference points, ``shape=(n, d)``.
    """
    n, d = X.shape
    F = np.empty((n, d, 2))
    F[:, :, 0] = 1.0 - X
    F[:, :, 1] = X
    f = [F[:, k] for k in range(d)]
    N = _outer(f)
    dN = np.empty((n, N.shape[1], d))
    for k in range(d):
        dN[:, :, k] = _outer([_DF if j == k else f[j] for j in range(d)])
    return N, dN


def forward(nodes: npt.NDArray, X: npt.NDArray) -> npt.NDArray[np.float64]:
    """Physical points ``(n, d)`` of reference points ``X`` under the maps of ``nodes``."""
    N, _ = shape_functions(X)
    return np.matmul(N[:, None, :], nodes)[:, 0, :]


def jacobian(nodes: npt.NDArray, dN: npt.NDArray) -> npt.NDArray[np.float64]:
    """Jacobians ``dx/dX`` ``(n, d, d)`` from the shape-function gradients ``dN``."""
    return np.matmul(nodes.transpose(0, 2, 1), dN)


def solve(J: npt.NDArray, r: npt.NDArray) -> npt.NDArray[np.float64]:
    """``J^-1 r`` for a stack of ``d x d`` systems ``(n, d, d)``, ``(n, d)`` (Cramer's rule)."""
    out = np.empty_like(r)
    if J.shape[1] == 2:
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        out[:, 0] = (J[:, 1, 1] * r[:, 0] - J[:, 0, 1] * r[:, 1]) / det
        out[:, 1] = (J[:, 0, 0] * r[:, 1] - J[:, 1, 0] * r[:, 0]) / det
        return out
    c0, c1, c2 = J[:, :, 0], J[:, :, 1], J[:, :, 2]  # columns; rows of J^-1 det J:
    rows = (np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1))
    det = np.einsum("ni,ni->n", c0, rows[0])
    for k, row in enumerate(rows):
        out[:, k] = np.einsum("ni,ni->n", row, r) / det
    return out


def reference_coordinates(
    nodes: npt.NDArray, x: npt.NDArray, maxit: int = 20, tol: float = 1e-14
) -> npt.NDArray[np.float64]:
    """Reference coordinates (not clipped) of points ``x`` under the maps of ``nodes``.

    Newton's method from the cell centre, vectorised over the points, until every
    step is below ``tol``, or (from the second step on) below 1e-8: convergence is
    quadratic, so the error left is then at round-off, about 1e-14 (which a step
    below 1e-14 may never reach: ``eps |x| / h`` is 1e-14 for ``h = 0.02``). One
    step is exact on parallelograms; a few suffice on other convex cells. Points
    far outside a strongly distorted cell may not converge: their coordinates are
    then outside the cell (or NaN), never inside.

    Args:
        nodes: Cell geometry nodes, ``shape=(n, 2^d, d)``.
        x: Physical points, ``shape=(n, >= d)`` (extra columns ignored).
        maxit: Most Newton steps.
        tol: Convergence tolerance on the step, in reference coordinates.
    """
    n, _, d = nodes.shape
    x = x[:, :d]
    X = np.full((n, d), 0.5)
    if n == 0:
        return X
    with np.errstate(all="ignore"):
        for it in range(maxit):
            N, dN = shape_functions(X)
            r = x - np.matmul(N[:, None, :], nodes)[:, 0, :]
            dX = solve(jacobian(nodes, dN), r)
            X = X + dX
            step = np.max(np.abs(dX))
            if step < tol or (it > 0 and step < 1e-8):
                break
    return X


def inside(X: npt.NDArray[np.float64], tol: float) -> npt.NDArray[np.bool_]:
    """Whether reference points lie in the unit square or cube, within ``tol`` (NaN: no)."""
    return np.all((X >= -tol) & (X <= 1.0 + tol), axis=1)


def pull_back(
    msh: dmesh.Mesh, cells: npt.NDArray[np.int32], x: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Reference coordinates of physical points in given degree-1 quad or hex cells.

    :func:`reference_coordinates` (Newton's method, vectorised over the points:
    exact in one step on parallelograms, as on rectangle meshes; converged to
    round-off, about 1e-14, on other cells).

    Args:
        msh: The mesh (tdim = gdim = 2 or 3).
        cells: Local cell index of each point, ``shape=(n,)``.
        x: Physical points, ``shape=(n, gdim)``.

    Returns:
        Reference points ``(n, d)`` clipped to the unit square or cube, and the
        Jacobians ``(n, d, d)`` of the map at them.
    """
    nodes = cell_nodes(msh, cells)
    X = np.clip(reference_coordinates(nodes, x), 0.0, 1.0)
    return X, jacobian(nodes, shape_functions(X)[1])


def tabulate_at(
    V: fem.FunctionSpace, X: npt.NDArray[np.float64], J: npt.NDArray[np.float64], derivatives: bool
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None]:
    """Scalar basis values ``(n, ndofs)`` and physical gradients ``(n, ndofs, d)``.

    Args:
        V: The space (its scalar basix element is used; blocked spaces repeat it per component).
        X: Reference points ``(n, d)``, one per cell.
        J: Jacobians ``(n, d, d)`` of the cells at those points.
        derivatives: Whether to return physical gradients (else ``None``).
    """
    element = V.element.basix_element
    if element.dof_transformations_are_identity is False:
        raise NotImplementedError(f"{element} needs DOF transformations; not supported")
    tab = element.tabulate(1 if derivatives else 0, X)
    values = tab[0, :, :, 0]
    if not derivatives:
        return values, None
    dref = np.moveaxis(tab[1 : 1 + X.shape[1], :, :, 0], 0, -1)  # (n, ndofs, d)
    invJ = np.linalg.inv(J)
    grads = np.einsum("nak,nkj->naj", dref, invJ)  # dphi/dx_j = dphi/dX_k dX_k/dx_j
    return values, grads
