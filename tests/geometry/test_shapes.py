# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The solid shapes of :mod:`fsi_dlm.geometry.shapes`: their meshes, gmsh surfaces and checks.

The rectangle must be exactly ``create_rectangle``'s mesh (and a gmsh file of it the
same nodes); the gmsh meshes of curved shapes must be all quadrilaterals with their
nodes on the exact curve, so that area and perimeter converge like ``h^2``. Every
check compares globally reduced or gathered quantities, so the tests run unchanged
under ``mpirun -n 1, 2``.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import math

from mpi4py import MPI

import gmsh
import numpy as np
import pytest

import ufl
from dolfinx import fem, mesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.msh_file import MshFile
from fsi_dlm.geometry.shape import SolidMesh
from fsi_dlm.geometry.shapes import Disk, Ellipse, HalfDisk, Rectangle, write_rectangle_msh

COMM = MPI.COMM_WORLD
CORNERS, CELLS = ((0.4, 0.0), (0.6, 0.8)), (4, 16)


# -- helpers ---------------------------------------------------------------------------
def _nodes(msh: mesh.Mesh) -> np.ndarray:
    """All owned node coordinates of the mesh, gathered and sorted."""
    n = msh.geometry.index_map().size_local
    x = np.concatenate(COMM.allgather(msh.geometry.x[:n, :2]))
    return x[np.lexsort(np.round(x, 10).T[::-1])]


def _num_cells(msh: mesh.Mesh) -> int:
    return COMM.allreduce(msh.topology.index_map(msh.topology.dim).size_local)


def _area(sm: SolidMesh) -> float:
    return COMM.allreduce(fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=sm.mesh))))


def _lengths(sm: SolidMesh) -> dict[str, float]:
    ds = ufl.Measure("ds", domain=sm.mesh, subdomain_data=sm.facet_tags)
    return {
        n: COMM.allreduce(fem.assemble_scalar(fem.form(1.0 * ds(t)))) for n, t in sm.parts.items()
    }


def _part_nodes(sm: SolidMesh, part: str) -> np.ndarray:
    """Coordinates of the nodes on the facets of ``part``, gathered."""
    facets = sm.facet_tags.find(sm.parts[part])
    nodes = mesh.entities_to_geometry(sm.mesh, 1, facets).ravel()
    return np.concatenate(COMM.allgather(sm.mesh.geometry.x[nodes, :2]))


def _ellipse_perimeter(a: float, b: float) -> float:
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)  # spectrally accurate (periodic)
    return float(np.mean(np.hypot(a * np.sin(t), b * np.cos(t))) * 2 * np.pi)


def _with_gmsh(build):
    """A writer of the mesh that ``build()`` makes in a fresh gmsh session."""

    def write(path):
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("test")
        build()
        gmsh.write(str(path))
        gmsh.finalize()

    return write


# -- the rectangle ---------------------------------------------------------------------
def test_rectangle_is_create_rectangle():
    sm = Rectangle(CORNERS, CELLS).mesh(COMM)
    ref = mesh.create_rectangle(
        COMM, [np.array(CORNERS[0]), np.array(CORNERS[1])], list(CELLS), mesh.CellType.quadrilateral
    )
    assert sm.mesh.topology.cell_type == mesh.CellType.quadrilateral
    assert _num_cells(sm.mesh) == _num_cells(ref) == CELLS[0] * CELLS[1]
    np.testing.assert_array_equal(_nodes(sm.mesh), _nodes(ref))
    assert sm.parts == {"base": 1, "top": 2, "left": 3, "right": 4}
    lengths = _lengths(sm)
    for part, exact in (("base", 0.2), ("top", 0.2), ("left", 0.8), ("right", 0.8)):
        assert lengths[part] == pytest.approx(exact, rel=1e-12)
    assert np.allclose(_part_nodes(sm, "base")[:, 1], 0.0)


def test_rectangle_msh_round_trip(tempdir):
    path = tempdir / "bar.msh"
    if COMM.rank == 0:
        write_rectangle_msh(path, CORNERS, CELLS)
    COMM.Barrier()
    shape = MshFile(path, require=("base",))
    assert shape.name == "bar"
    sm, ref = shape.mesh(COMM), Rectangle(CORNERS, CELLS).mesh(COMM)
    assert sm.mesh.geometry.x.shape[1] == 3 and sm.mesh.geometry.dim == 2
    assert _num_cells(sm.mesh) == _num_cells(ref.mesh)
    np.testing.assert_allclose(_nodes(sm.mesh), _nodes(ref.mesh), rtol=0, atol=1e-14)
    assert set(sm.parts) == {"base", "top", "left", "right"}
    lengths = _lengths(sm)
    assert lengths["base"] == pytest.approx(0.2, rel=1e-12)
    assert lengths["left"] == pytest.approx(0.8, rel=1e-12)
    assert np.allclose(_part_nodes(sm, "base")[:, 1], 0.0)
    # The polygon of the file's boundary: its area, box, inside.
    assert shape.area() == pytest.approx(0.16, rel=1e-12)
    assert np.allclose(shape.bounds(), CORNERS)
    inside = shape.contains(
        np.array([[0.5, 0.4], [0.4, 0.8], [0.6, 0.3], [0.7, 0.4], [0.5, -1e-3]])
    )
    assert inside.tolist() == [True, True, True, False, False]


# -- the curved shapes -----------------------------------------------------------------
def _on_curve(shape, x: np.ndarray) -> np.ndarray:
    """How far (in the curve's implicit equation) the points are off the shape's curve."""
    d = x - np.asarray(shape.center)  # (a Disk is an Ellipse with a = b = radius)
    c, s = math.cos(shape.angle), math.sin(shape.angle)
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    return np.abs((u / shape.a) ** 2 + (v / shape.b) ** 2 - 1)


CURVED = {
    "disk": (lambda h: Disk((0.5, 0.5), 1.0, h), {"boundary": 2 * np.pi}),
    "ellipse": (
        lambda h: Ellipse((0.2, -0.1), 1.0, 0.5, angle=0.6, h=h),
        {"boundary": _ellipse_perimeter(1.0, 0.5)},
    ),
    "ellipse-eccentric": (
        lambda h: Ellipse((0.2, -0.1), 1.0, 1 / 3, angle=0.6, h=h, nodes="eccentric"),
        {"boundary": _ellipse_perimeter(1.0, 1 / 3)},
    ),
    "half-disk": (lambda h: HalfDisk((1.0, 0.0), 1.0, h), {"base": 2.0, "arc": np.pi}),
}


def _axes_ratio(sm: SolidMesh, shape: Ellipse) -> float:
    """``sqrt`` of the ratio of the mesh's central second moments along the ellipse's axes."""
    X = ufl.SpatialCoordinate(sm.mesh)
    c, s = np.cos(shape.angle), np.sin(shape.angle)
    d = X - ufl.as_vector(shape.center)
    u, v = c * d[0] + s * d[1], -s * d[0] + c * d[1]  # the axes' frame (centroid: the centre)
    dx = ufl.dx(domain=sm.mesh, metadata={"quadrature_degree": 4})
    m = [COMM.allreduce(fem.assemble_scalar(fem.form(f * f * dx))) for f in (u, v)]
    return float(np.sqrt(m[0] / m[1]))


def test_eccentric_nodes_keep_the_axes_ratio():
    """Boundary nodes evenly spaced in the eccentric angle: an affine image of a regular polygon.

    Its second moments are those of the regular polygon (isotropic) stretched by ``a`` and
    ``b``, so their axes ratio is ``a / b`` exactly, where the nodes evenly spaced in arc
    length give a blunter polygon (fewer nodes at the ends of the major axis).
    """
    a, b, h = 0.15, 0.05, 0.0234375  # the shear-particle ellipse of aspect 3 at F(128x64)
    ecc, arc = (Ellipse((0.1, 0.2), a, b, angle=0.3, h=h, nodes=n) for n in ("eccentric", "arc"))
    sm = ecc.mesh(COMM)
    x = _part_nodes(sm, "boundary")
    assert _on_curve(ecc, x).max() < 1e-12
    c, s = np.cos(ecc.angle), np.sin(ecc.angle)
    d = x - np.asarray(ecc.center)
    t = np.unique(
        np.round(np.arctan2((-s * d[:, 0] + c * d[:, 1]) / b, (c * d[:, 0] + s * d[:, 1]) / a), 12)
    )
    steps = np.diff(np.r_[t, t[0] + 2 * np.pi])
    assert steps.max() - steps.min() < 1e-6 * steps.mean()  # measured 30 nodes
    assert _axes_ratio(sm, ecc) == pytest.approx(a / b, rel=1e-10)
    assert abs(_axes_ratio(arc.mesh(COMM), arc) / (a / b) - 1) > 5e-3  # measured -1.0 %
    with pytest.raises(ConfigError, match="nodes = 'even'"):
        Ellipse((0, 0), a, b, h=h, nodes="even")


@pytest.mark.parametrize("kind", list(CURVED))
def test_curved_mesh(kind):
    make, perimeter = CURVED[kind]
    errors = []
    for h in (0.2, 0.1):
        shape = make(h)
        sm = shape.mesh(COMM)
        assert sm.mesh.topology.cell_type == mesh.CellType.quadrilateral
        assert sm.mesh.geometry.dim == 2 and sm.mesh.geometry.cmaps[0].degree == 1
        assert set(sm.parts) == set(perimeter)
        errors.append(abs(_area(sm) - shape.area()))
        assert errors[-1] <= h**2
        for part, exact in _lengths(sm).items():
            assert exact == pytest.approx(perimeter[part], rel=h**2)
        curve = "arc" if kind == "half-disk" else "boundary"
        assert _on_curve(shape, _part_nodes(sm, curve)).max() < 1e-12
        if kind == "half-disk":
            assert np.abs(_part_nodes(sm, "base")[:, 1]).max() < 1e-14
        # every node inside the closed shape and its box
        x = _nodes(sm.mesh)
        assert shape.contains(x).all()
        (x0, y0), (x1, y1) = shape.bounds()
        assert (x[:, 0] >= x0 - 1e-12).all() and (x[:, 0] <= x1 + 1e-12).all()
        assert (x[:, 1] >= y0 - 1e-12).all() and (x[:, 1] <= y1 + 1e-12).all()
        assert np.allclose([x.min(axis=0), x.max(axis=0)], shape.bounds(), atol=h**2)
    assert errors[1] < 0.4 * errors[0]  # like h^2


def test_contains_and_bounds():
    disk = Disk((1.0, 2.0), 0.5, 0.1)
    assert disk.bounds() == ((0.5, 1.5), (1.5, 2.5))
    assert disk.contains(
        np.array([[1.0, 2.0], [1.5, 2.0], [1.5, 2.01], [1.36, 2.36]])
    ).tolist() == [
        True,
        True,
        False,
        False,
    ]
    ell = Ellipse((0.0, 0.0), 2.0, 1.0, angle=np.pi / 2, h=0.5)
    np.testing.assert_allclose(ell.bounds(), ((-1, -2), (1, 2)), atol=1e-15)
    assert ell.contains(np.array([[0, 2], [1, 0], [0, 2.01], [1.01, 0]])).tolist() == [
        True,
        True,
        False,
        False,
    ]
    assert ell.area() == pytest.approx(2 * np.pi)
    dome = HalfDisk((0.0, 0.0), 1.0, 0.2)
    assert dome.bounds() == ((-1.0, 0.0), (1.0, 1.0))
    assert dome.contains(np.array([[0, 0], [0, 1], [0, -0.01], [0.8, 0.8]])).tolist() == [
        True,
        True,
        False,
        False,
    ]
    assert dome.area() == pytest.approx(np.pi / 2)
    bar = Rectangle(CORNERS, CELLS)
    assert bar.contains(np.array([[0.4, 0.0], [0.5, 0.9]])).tolist() == [True, False]
    assert bar.area() == pytest.approx(0.16)


def test_occ_surfaces(tempdir):
    """Each shape's occ() surface in the caller's gmsh model has the shape's area.

    A mesh() in between must leave the caller's model current and its options as they were.
    """
    path = tempdir / "bar.msh"
    if COMM.rank == 0:
        write_rectangle_msh(path, CORNERS, CELLS)
    COMM.Barrier()
    shapes = [
        Rectangle(CORNERS, CELLS),
        Disk((0.5, 0.5), 0.2, 0.1),
        Ellipse((0, 0), 0.3, 0.5, angle=0.3, h=0.1),
        HalfDisk((2.0, 0.0), 0.3, 0.1),
        MshFile(path),
    ]
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.Algorithm", 5)
        gmsh.model.add("caller")
        surfaces = [s.occ() for s in shapes]
        shapes[1].mesh(MPI.COMM_SELF)
        assert gmsh.model.getCurrent() == "caller"
        assert gmsh.option.getNumber("Mesh.Algorithm") == 5
        gmsh.model.occ.synchronize()
        for shape, s in zip(shapes, surfaces, strict=True):
            assert gmsh.model.occ.getMass(2, s) == pytest.approx(shape.area(), rel=1e-10)
            lo, hi = np.array(gmsh.model.getBoundingBox(2, s)).reshape(2, 3)[:, :2]
            np.testing.assert_allclose([lo, hi], shape.bounds(), atol=1e-6)
    finally:
        gmsh.finalize()
    Disk((0, 0), 1, 0.5).mesh(COMM)
    assert not gmsh.isInitialized()


def test_msh_file_with_hole(tempdir):
    """A user's quad mesh of an annulus: its outline polygon has a hole."""
    path = tempdir / "ring.msh"

    def ring():
        occ = gmsh.model.occ
        out, _ = occ.cut([(2, occ.addDisk(0, 0, 0, 1, 1))], [(2, occ.addDisk(0, 0, 0, 0.5, 0.5))])
        occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [out[0][1]], name="solid")
        curves = [abs(c) for _, c in gmsh.model.getBoundary(out, oriented=False)]
        gmsh.model.addPhysicalGroup(1, curves, name="wall")
        for k, v in (("Mesh.RecombineAll", 1), ("Mesh.RecombinationAlgorithm", 2)):
            gmsh.option.setNumber(k, v)
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.2)
        gmsh.model.mesh.generate(2)

    if COMM.rank == 0:
        _with_gmsh(ring)(path)
    COMM.Barrier()
    shape = MshFile(path, name="ring", require="wall")
    sm = shape.mesh(COMM)
    assert set(sm.parts) == {"wall"}
    assert _area(sm) == pytest.approx(shape.area(), rel=1e-12)
    assert shape.area() == pytest.approx(0.75 * np.pi, rel=0.05)
    assert shape.contains(np.array([[0, 0], [0.75, 0], [0, -0.9], [1.1, 0]])).tolist() == [
        False,
        True,
        True,
        False,
    ]
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        s = shape.occ()
        gmsh.model.occ.synchronize()
        assert gmsh.model.occ.getMass(2, s) == pytest.approx(shape.area(), rel=1e-10)
    finally:
        gmsh.finalize()


# -- bad input -------------------------------------------------------------------------
def _box():
    gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(3, [1], name="solid")
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(3)


def _tilted():
    gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
    gmsh.model.occ.rotate([(2, 1)], 0, 0, 0, 1, 0, 0, 0.5)
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(2, [1], name="solid")
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(2)


def _triangles():
    gmsh.model.occ.addDisk(0, 0, 0, 1, 1)
    gmsh.model.occ.synchronize()
    gmsh.model.addPhysicalGroup(2, [1], name="solid")
    gmsh.model.addPhysicalGroup(1, [1], name="base")
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(2)


def _text(text):
    def write(path):
        path.write_text(text)

    return write


#: case: (file name, how rank 0 writes it (None: not at all), words of the message)
BAD_FILES = {
    "missing": ("nothere.msh", None, ["nothere.msh", "no such file"]),
    "suffix": ("bar.geo", _text("Point(1) = {0, 0, 0};\n"), ["bar.geo", ".msh"]),
    "text": ("junk.msh", _text("Point(1) = {0, 0, 0};\n"), ["junk.msh", "not a gmsh"]),
    "3d": ("box.msh", _with_gmsh(_box), ["box.msh", "3D"]),
    "tilted": ("tilted.msh", _with_gmsh(_tilted), ["tilted.msh", "not a 2D mesh"]),
    "triangles": ("tri.msh", _with_gmsh(_triangles), ["tri.msh", "quadrilaterals", "Triangle"]),
    "group": (
        "bar.msh",
        lambda path: write_rectangle_msh(path, CORNERS, CELLS),
        ["bar.msh", "'clamp'", "'base'", "'top'"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_mesh_file(tempdir, case):
    name, write, words = BAD_FILES[case]
    if COMM.rank == 0 and write is not None:
        write(tempdir / name)
    COMM.Barrier()
    with pytest.raises(ConfigError) as info:
        MshFile(tempdir / name, require=("clamp",) if case == "group" else ()).mesh(COMM)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message
    assert not gmsh.isInitialized()


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: Disk((0, 0), -1.0, 0.1), ["radius = -1.0", "positive"]),
        (lambda: Disk((0, 0), 1.0, 0.0), ["h = 0.0", "positive"]),
        (lambda: Disk((0, 0), 1.0, 2.5), ["h = 2.5", "larger than the shape", "radius 1"]),
        (lambda: Disk((0, "x"), 1.0, 0.1), ["center[1] = 'x'"]),
        (lambda: Ellipse((0, 0), 1.0, 0.0, h=0.1), ["b = 0.0"]),
        (lambda: Ellipse((0, 0), 1.0, 0.2, h=0.3), ["h = 0.3", "larger than the shape"]),
        (lambda: Ellipse((0, 0), 1.0, 0.5), ["h = None"]),
        (lambda: HalfDisk((0, 0), 0.1, 0.2), ["h = 0.2", "larger than the shape"]),
        (lambda: HalfDisk((0, 0), 0.0, 0.2), ["radius = 0.0"]),
        (lambda: Rectangle(((1, 0), (0, 1)), (2, 2)), ["corners = ((1, 0), (0, 1))"]),
        (lambda: Rectangle(CORNERS, (0, 2)), ["cells = (0, 2)"]),
    ],
)
def test_bad_shape(make, words):
    with pytest.raises(ConfigError) as info:
        make()
    for word in words:
        assert word in str(info.value), str(info.value)
