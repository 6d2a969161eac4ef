# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A sliding bi-periodic frame (Lees-Edwards) in simple shear, with or without a particle.

The frame ``[-L/2, L/2] x [-H/2, H/2]`` (``--frame LxH``) has no wall: it is
periodic left-right, and its top is the periodic image of its bottom shifted
by ``s(t) = s_0 + gamma H t`` (mod ``L``; ``--shift`` is ``s_0``) and moving
``gamma H`` faster (the velocity jump ``(gamma H, 0)``), as in the sliding
bi-periodic frames of Hwang, Hulsen and Meijer (J. Comput. Phys. 194, 2004).
The engine pairs top and bottom by L2 projection (:mod:`fsi_dlm.fem.periodic`,
``mortar``, the default of ``--sliding-pairing``), exact for the linear shear
``(gamma y, 0)`` at every shift, or nodally (``--sliding-pairing nodal``: the
top and bottom traces agree exactly at the top nodes, not between them; the
linear shear is not exact; docs/frames.md has the measured trade-off).
The velocity's constant mode (no wall) is fixed by its mean over the frame
(``Fluid.mean_velocity``, the mean of the shear, ``(0, --drift)``): with no
drift the frame's centre is at rest; with it the flow is ``(gamma y,
drift)`` (a uniform vertical velocity is compatible with the sliding frame)
and a particle crosses the sliding top; the pressure's constant by its zero
mean.

``--particles 1`` (the default) puts one free particle at ``(--center-x,
--center-y)`` (the centre by default), with the options of ``shear-particle``
(disk or ellipse); ``--particles 0`` leaves the frame empty, whose exact
solution is the linear shear. A particle may straddle the frame's sides: its
mesh keeps its own (unwrapped) coordinates, so its trajectory is continuous,
and the engine evaluates the fluid at the images of its points inside the
frame (``x - (s, H)`` across the top, as many periods as it has drifted),
adding the jump ``(gamma H, 0)`` to the velocity there.

``--particles N`` (N >= 2) is a suspension: N equal particles, each its own
free solid, at random non-overlapping positions (random sequential addition,
:func:`fsi_dlm.physics.suspension.place`, ``--seed``; the centre options are then
unused). ``--area-fraction phi`` sets their size (``phi L H = N pi a b``; a
disk's radius, or an ellipse's semi-major axis at ``--aspect``); ``--radius``
without it. Particles closer than ``R_i + R_j + rho`` (``R`` the radius or
semi-major axis; ``rho = --repulsion-range`` fluid cells) repel each other and
their periodic images by the collision force of Glowinski et al. (1999), see
:class:`Repulsion`; centroids closer than ``R_i + R_j`` minus half a fluid
cell stop the run (exit 3, state kept).
"""

import math

from mpi4py import MPI

import numpy as np

from fsi_dlm.physics import suspension
from fsi_dlm.problems import (
    Boundary,
    ConfigError,
    Paired,
    Param,
    Periodic,
    Setup,
    rectangle_fluid,
    side,
    solid,
)
from fsi_dlm.problems.shear_particle import SOLID_NODES

__all__ = [
    "DEFAULT_RADIUS",
    "DESCRIPTION",
    "ENGINE_DEFAULTS",
    "NAME",
    "OVERLAP_CELLS",
    "PARAMETERS",
    "PLACEMENT_TRIES",
    "Repulsion",
    "build",
    "capillary",
    "centres",
    "closest_approach",
    "fluid_cell",
    "linear_shear",
    "names",
    "particles",
    "radius",
    "repulsion_range",
    "shape",
    "validate",
]

NAME = "shear-frame"
DESCRIPTION = "a sliding bi-periodic (Lees-Edwards) frame in simple shear, a particle optional"

#: The engine's defaults for this problem: physical time, a step of 1/50 of the shear time.
ENGINE_DEFAULTS = {"dt": 0.02, "t_end": 5.0}

PARAMETERS = [
    Param("frame", "1x1", "frame size LxH, centred at the origin", kind="size"),
    Param("fluid", "32x32", "fluid mesh NXxNY", kind="mesh"),
    Param("shear_rate", 1.0, "shear rate gamma (the top image moves gamma H faster)"),
    Param("shift", 0.0, "initial shift s_0 of the top image (s = s_0 + gamma H t mod L)", "float"),
    Param(
        "sliding_pairing",
        "mortar",
        "top/bottom pairing: L2 projection (exact linear shear) or nodal (traces equal at the "
        "top nodes)",
        kind="choice",
        choices=("mortar", "nodal"),
    ),
    Param(
        "drift",
        0.0,
        "mean vertical velocity of the frame (the flow (gamma y, drift)): particles cross the top",
        kind="float",
    ),
    Param("particles", 1, "number of particles (0: the empty frame, 1: one at the centre)", "int"),
    Param("area_fraction", None, "area fraction of the particles (sets their size)"),
    Param(
        "seed",
        0,
        "seed (0 or more) of the particles' random positions (2 or more particles)",
        "int",
    ),
    Param("shape", "disk", "particle shape", kind="choice", choices=("disk", "ellipse")),
    Param(
        "radius",
        None,
        "disk radius, or the ellipse's semi-major axis (0.1 without --area-fraction)",
    ),
    Param("aspect", 2.0, "ellipse: semi-major over semi-minor axis (>= 1)"),
    Param("angle", 0.0, "initial angle of the major axis from the x axis (radians)", kind="float"),
    SOLID_NODES,
    Param("center_x", 0.0, "x of the particle's centre (in the frame)", kind="float"),
    Param("center_y", 0.0, "y of the particle's centre (in the frame)", kind="float"),
    Param("solid_h", None, "solid mesh size (default 1.5 fluid cells)"),
    Param("repulsion_range", 1.5, "range rho of the particles' repulsion, in fluid cells"),
    Param("repulsion", 30.0, "repulsion at contact over eta gamma (R_i + R_j)"),
    Param("E", 3.0e3, "Young's modulus (mu = E/3; Ca = eta gamma / mu)"),
    Param("eta", 1.0, "fluid viscosity"),
    Param(
        "solid_model",
        "neo-hookean",
        "solid material",
        kind="choice",
        choices=("linear", "neo-hookean"),
    ),
]


#: Centroids closer than the sum of the radii minus this many fluid cells: the particles
#: overlap despite the repulsion (a deformed elastic particle may flatten a little).
OVERLAP_CELLS = 0.5

#: Candidate positions drawn in all before the placement gives up (a few hundred place 16
#: disks at phi = 0.2; 20000 refuse an impossible request within about a second).
PLACEMENT_TRIES = 20_000

#: Default particle size without ``--area-fraction``.
DEFAULT_RADIUS = 0.1


def fluid_cell(p) -> float:
    """The larger side of a fluid cell."""
    (L, H), (nx, ny) = p.frame, p.fluid
    return max(L / nx, H / ny)


def radius(p) -> float:
    """The particles' radius (disk) or semi-major axis (ellipse).

    From ``--area-fraction`` if given (``phi L H = N pi a b``, ``b = a / aspect``
    for an ellipse), else ``--radius`` (0.1 by default).

    Raises:
        ConfigError: ``--area-fraction`` outside ``(0, 0.6]``, given without
            particles, or with a ``--radius`` that does not match it.
    """
    if p.area_fraction is None:
        return DEFAULT_RADIUS if p.radius is None else p.radius
    if p.particles < 1:
        raise ConfigError(
            f"area_fraction = {p.area_fraction!r}: given with particles = {p.particles}; "
            "give at least one particle"
        )
    a = suspension.radius_for(p.particles, p.area_fraction, p.frame)
    if p.shape == "ellipse":
        a *= math.sqrt(p.aspect)  # pi a (a / aspect) = pi a_disk^2
    if p.radius is not None and not math.isclose(p.radius, a, rel_tol=1e-9):
        raise ConfigError(
            f"radius = {p.radius!r}: inconsistent with area_fraction = {p.area_fraction!r} "
            f"({p.particles} particle(s) in the frame {p.frame[0]:g}x{p.frame[1]:g} give "
            f"{a:.6g}); give one of them"
        )
    return a


def repulsion_range(p) -> float:
    """The repulsion's range ``rho`` beyond contact (a length)."""
    return p.repulsion_range * fluid_cell(p)


def centres(p) -> np.ndarray:
    """The particles' centres ``(N, 2)``: the centre options for one, random for more.

    Raises:
        ConfigError: The frame is smaller than a particle, or the particles
            cannot be placed (after how many tries).
    """
    if p.particles <= 1:
        return np.array([[p.center_x, p.center_y]])[: p.particles]
    # no two closer than the repulsion's range: the force starts at zero
    return suspension.place(
        p.particles, radius(p), p.frame, p.seed, gap=repulsion_range(p), tries=PLACEMENT_TRIES
    )


def shape(p, center=None, name: str = "particle"):
    """A particle's shape (:mod:`fsi_dlm.geometry.shapes`) at ``center`` or the centre options."""
    from fsi_dlm.problems import shapes

    h = p.solid_h if p.solid_h is not None else 1.5 * fluid_cell(p)
    c = (p.center_x, p.center_y) if center is None else tuple(float(v) for v in center)
    a = radius(p)
    if p.shape == "disk":
        return shapes.Disk(c, a, h, name=name)
    return shapes.Ellipse(c, a, a / p.aspect, p.angle, h, name=name, nodes=p.solid_nodes)


def names(p) -> list[str]:
    """The solids' names: ``particle`` for one, ``particle1`` ... for more."""
    return ["particle"] if p.particles == 1 else [f"particle{i + 1}" for i in range(p.particles)]


def validate(p) -> None:
    """Particles smaller than the frame and placeable, one's centre inside; in time; aspect >= 1.

    Also a seed of 0 or more (numpy's generator takes no negative seed), whatever the
    number of particles.
    """
    if p.particles < 0:
        raise ConfigError(f"particles = {p.particles!r}: must be 0 or more")
    if p.seed < 0:
        raise ConfigError(f"seed = {p.seed!r}: must be 0 or more (a seed of numpy's generator)")
    if p.particles and p.steady:
        raise ConfigError(
            "steady = True: a free particle in the frame turns and has no steady state at rest; "
            "run it in time (--t-end)"
        )
    if p.aspect < 1.0:
        raise ConfigError(f"aspect = {p.aspect!r}: must be at least 1 (semi-major over minor)")
    radius(p)  # refuses an area fraction out of range or at odds with --radius
    if not p.particles:
        return
    (L, H) = p.frame
    if p.particles > 1:
        centres(p)  # refuses a frame smaller than a particle and what cannot be placed
        return
    (x0, y0), (x1, y1) = shape(p).bounds()
    if x1 - x0 >= L or y1 - y0 >= H:
        raise ConfigError(
            f"frame = {L:g}x{H:g}: smaller than the particle ({x1 - x0:.3g} x {y1 - y0:.3g}); "
            "enlarge the frame or shrink the particle"
        )
    if abs(p.center_x) >= L / 2 or abs(p.center_y) >= H / 2:
        raise ConfigError(
            f"center_x, center_y = {p.center_x!r}, {p.center_y!r}: the particle's centre must lie "
            f"inside the frame {L:g}x{H:g} centred at the origin"
        )


class Repulsion:
    """The particles' collision forces, set on their solids at the start of every step.

    Glowinski, Pan, Hesla and Joseph (Int. J. Multiphase Flow 25, 1999, eq.
    (2.12)) with the nearest images of the sheared frame
    (:func:`fsi_dlm.physics.suspension.pair_forces`), from the particles' centroids
    at the start of the step (:func:`fsi_dlm.diagnostics.particles.measure` of their
    displacement: explicit in time). Each particle's force ``F_i`` is applied
    as the uniform force density ``F_i / |Omega_i|`` over its undeformed area
    (``SolidBody.force``): a uniform density has no moment about the
    centroid, as the central force of the model on a rigid disk, and does not
    load the boundary nodes alone (which would dent an elastic particle where
    it is close to another, and a force concentrated on the few boundary
    multipliers in the gap is less smooth in time).

    ``eps`` is set so that the force at contact (``d = R_i + R_j``, where it is
    ``rho^2 / eps``) is ``repulsion * eta * gamma * (R_i + R_j)`` for the mean
    radius: the 2D drag of a disk moving at the approach speed ``gamma (R_i +
    R_j)`` of two disks on streamlines a diameter apart is ``4 pi eta U / (ln(L
    / R) - 1.3)``, about ``10 eta U`` in the frames used here, so the default
    ``repulsion = 30`` stops an approach at the shear rate with a margin of about
    3. Its stiffness ``2 rho / eps`` times the disk's mobility ``1 / (10 eta)``
    bounds an explicit step: ``dt < 10 rho / (repulsion gamma (R_i + R_j))``
    (0.06 / gamma for 16 disks at phi = 0.2 on 64 x 64 cells).

    Attributes:
        moment: The correction of the bulk stress's multiplier moment (2 x 2):
            ``-sum F_ij (d_ij - (c_i - c_j))^T`` over the interacting pairs
            (see :mod:`fsi_dlm.diagnostics.bulk`).
        closest: The smallest gap ``d - R_i - R_j`` seen so far (over pairs and steps).
    """

    def __init__(self, p, radii: np.ndarray, names_: list[str]):
        self.frame = tuple(p.frame)
        self.shift0, self.rate = float(p.shift), p.shear_rate * p.frame[1]
        self.radii = np.asarray(radii, dtype=float)
        self.names = list(names_)
        self.rho = repulsion_range(p)
        mean = 2.0 * float(np.mean(self.radii))
        self.eps = self.rho**2 / (p.repulsion * p.eta * p.shear_rate * mean)
        self.tolerance = OVERLAP_CELLS * fluid_cell(p)
        self.moment = None
        self.closest = math.inf
        self._areas = None

    def apply(self, solver) -> None:
        """Set each particle's force from the centroids now; refuse overlapping particles.

        Raises:
            SolverError: Two particles (or images) closer than the sum of their
                radii minus the tolerance.

        Note:
            Collective.
        """
        import ufl
        from dolfinx import fem
        from fsi_dlm.diagnostics.particles import measure
        from fsi_dlm.engine.result import SolverError

        bodies = {b.name: b for b in solver.solids}
        bodies = [bodies[n] for n in self.names]
        if self._areas is None:
            self._areas = [
                b.mesh.comm.allreduce(
                    fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=b.mesh))), op=MPI.SUM
                )
                for b in bodies
            ]
        c = np.array([measure(b.u)["centroid"] for b in bodies])
        t = float(getattr(solver, "t", 0.0) or 0.0)
        shift = self.shift0 + self.rate * t
        pairs = suspension.pair_forces(c, self.radii, self.frame, shift, self.rho, self.eps)
        F = np.zeros_like(c)
        moment = np.zeros((2, 2))
        for i, j, d, f in pairs:
            dist = float(np.linalg.norm(d))
            gap = dist - self.radii[i] - self.radii[j]
            self.closest = min(self.closest, gap)
            if gap < -self.tolerance:
                raise SolverError(
                    f"particles {self.names[i]!r} and {self.names[j]!r} overlap despite the "
                    f"repulsion: centroids {dist:.4g} apart, radii sum "
                    f"{self.radii[i] + self.radii[j]:.4g}; raise --repulsion or lower --dt"
                )
            F[i] += f
            F[j] -= f
            moment -= np.outer(f, d - (c[i] - c[j]))
        for b, area, Fi in zip(bodies, self._areas, F, strict=True):
            b.force.value[:] = Fi / area
        self.moment = moment


def linear_shear(gamma: float):
    """The exact empty-frame velocity ``(gamma y, 0)`` as a function of points ``x``."""
    return lambda x: np.vstack([gamma * x[1], np.zeros_like(x[1])])


def build(p, comm, at: np.ndarray | None = None) -> Setup:
    """The sliding frame and its particles (at the centres ``at``, by default :func:`centres`)."""
    (L, H), g = p.frame, p.shear_rate
    s = max(L, H)
    fluid = rectangle_fluid(
        comm,
        ((-L / 2, -H / 2), (L / 2, H / 2)),
        p.fluid,
        [
            Boundary("left", Paired(), side(0, -L / 2, s)),
            Boundary("right", Periodic("left"), side(0, L / 2, s)),
            Boundary("bottom", Paired(), side(1, -H / 2, s)),
            Boundary(
                "top",
                Periodic(
                    "bottom",
                    shift=p.shift,
                    rate=g * H,
                    jump=(g * H, 0.0),
                    pairing=p.sliding_pairing,
                ),
                side(1, H / 2, s),
            ),
        ],
        eta=p.eta,
    )
    fluid.mean_velocity = (0.0, p.drift)  # the shear's mean over the centred frame, the drift
    return Setup(fluid, *particles(p, comm, centres(p) if at is None else np.asarray(at)))


def particles(p, comm, at: np.ndarray) -> tuple[list, "Repulsion | None"]:
    """The particles' solids at the centres ``at`` and, for two or more, their repulsion.

    Note:
        Collective.
    """
    loaded = len(at) > 1
    labels = names(p) if len(at) == p.particles else [f"particle{i + 1}" for i in range(len(at))]
    solids = [
        solid(comm, shape(p, c, name), p.E / 3.0, p.set, material=p.solid_model, loaded=loaded)
        for c, name in zip(at, labels, strict=True)
    ]
    forces = Repulsion(p, np.full(len(at), radius(p)), labels) if loaded else None
    return solids, forces


def capillary(p) -> float:
    """``Ca = eta gamma / mu``."""
    return p.eta * p.shear_rate / (p.E / 3.0)


def closest_approach(p, particles: list[dict]) -> dict:
    """The smallest surface gap ``|d_ij| - R_i - R_j`` over the pairs and the recorded times.

    Args:
        p: The run's values.
        particles: ``summary.json``'s ``particles`` (each with ``t`` and ``centroid``).

    Returns:
        ``{"gap", "t", "pair"}`` (gap in lengths; negative: the centroids closer than a
        diameter), or the gap ``inf`` for fewer than two particles.
    """
    a = radius(p)
    best = {"gap": math.inf, "t": None, "pair": None}
    if len(particles) < 2:
        return best
    t = np.asarray(particles[0]["t"])
    c = np.array([r["centroid"] for r in particles])  # (n, times, 2)
    H = p.frame[1]
    for k, tk in enumerate(t):
        shift = p.shift + p.shear_rate * H * tk
        for i in range(len(c)):
            d = suspension.separation(c[i, k], c[i + 1 :, k], p.frame, shift)
            if d.size:
                gaps = np.linalg.norm(d, axis=-1) - 2 * a
                j = int(np.argmin(gaps))
                if gaps[j] < best["gap"]:
                    best = {"gap": float(gaps[j]), "t": float(tk), "pair": [i + 1, i + 2 + j]}
    return best
