# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Particles in a (sliding) bi-periodic frame: placement, image distances, repulsion.

Pure geometry, no finite elements: what a suspension problem needs before and
between the solves.

* :func:`radius_for` gives the disk radius of ``N`` equal disks at the area
  fraction ``phi`` of an ``L x H`` frame, ``phi L H = N pi a^2``.
* :func:`place` puts ``N`` disks at random positions (random sequential
  addition, numpy's ``default_rng(seed)``: the same positions on every rank and
  every run), no two closer than a gap, measured between periodic images.
* :func:`separation` is the shortest vector between two points of the sheared
  periodic frame (Lees and Edwards, *J. Phys. C* 5, 1972): an image across the
  top boundary is shifted in x by the frame's current shift ``s = gamma H t``
  (mod ``L``).
* :func:`repulsion` is the short-range collision force of Glowinski, Pan,
  Hesla and Joseph (*Int. J. Multiphase Flow* 25, 1999, 755-794, eq. (2.12)):
  for particles ``i, j`` of radii ``R_i, R_j`` whose centres are ``d_ij`` apart,

      F_ij = (1 / eps) (R_i + R_j + rho - d_ij)^2 (x_i - x_j) / d_ij   if d_ij < R_i + R_j + rho,

  zero otherwise: ``rho`` is the force's range (a fraction of a fluid cell in
  their paper) and ``eps`` a small stiffness parameter. Every pair (with the
  nearest image) is counted once, so the forces sum to zero (Newton's third law).

Why written here: no library in the stack places particles in a sheared
periodic frame or has this collision model; all of it is a few lines of numpy.
"""

import math

import numpy as np
import numpy.typing as npt

from fsi_dlm.errors import ConfigError

__all__ = [
    "MAX_AREA_FRACTION",
    "pair_forces",
    "place",
    "radius_for",
    "repulsion",
    "separation",
]

#: Area fractions beyond this are refused: random sequential addition of equal
#: disks jams near 0.547 (Hinrichsen, Feder and Jossang, *J. Stat. Phys.* 44, 1986).
MAX_AREA_FRACTION = 0.6


def radius_for(n: int, phi: float, frame: tuple[float, float]) -> float:
    """The radius of ``n`` equal disks that cover the fraction ``phi`` of the frame.

    Raises:
        ConfigError: ``phi`` outside ``(0, MAX_AREA_FRACTION]`` or ``n < 1``.
    """
    if not 0.0 < phi <= MAX_AREA_FRACTION:
        raise ConfigError(f"area_fraction = {phi!r}: must be in (0, {MAX_AREA_FRACTION}]")
    if n < 1:
        raise ConfigError(f"particles = {n!r}: must be at least 1")
    L, H = frame
    return math.sqrt(phi * L * H / (n * math.pi))


def separation(
    a: npt.ArrayLike, b: npt.ArrayLike, frame: tuple[float, float], shift: float = 0.0
) -> np.ndarray:
    """The shortest vector from ``b`` to ``a`` over the images of the sheared periodic frame.

    Args:
        a: Points, shape ``(..., 2)``.
        b: Points, broadcast against ``a``.
        frame: ``(L, H)``.
        shift: The current x shift of the top image relative to the bottom one.

    Returns:
        ``a - b`` moved to its nearest image, shape ``(..., 2)``.
    """
    L, H = frame
    d0 = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    k0 = np.round(d0[..., 1] / H)
    best, best_norm = None, None
    # the image k frames up is shifted by k * shift: the nearest in y alone need not be the
    # nearest, so its two neighbours are tried too
    for k in (k0 - 1, k0, k0 + 1):
        d = np.array(d0, copy=True)
        d[..., 1] -= k * H
        d[..., 0] -= k * shift
        d[..., 0] -= L * np.round(d[..., 0] / L)
        n = np.linalg.norm(d, axis=-1)
        if best is None:
            best, best_norm = d, n
        else:
            closer = n < best_norm
            best = np.where(closer[..., None], d, best)
            best_norm = np.minimum(n, best_norm)
    return best


def place(
    n: int,
    radius: float,
    frame: tuple[float, float],
    seed: int,
    gap: float = 0.0,
    tries: int = 100_000,
) -> np.ndarray:
    """Random non-overlapping centres of ``n`` disks in the periodic frame.

    Args:
        n: Number of disks.
        radius: Their radius.
        frame: ``(L, H)``; centres lie in ``[-L/2, L/2) x [-H/2, H/2)``.
        seed: Seed of numpy's generator (the same positions everywhere).
        gap: The smallest allowed distance between two disks' surfaces.
        tries: Candidate positions drawn in all before giving up.

    Returns:
        Centres, shape ``(n, 2)``.

    Raises:
        ConfigError: The frame is smaller than a disk, or the disks could not
            be placed within ``tries`` candidates.
    """
    L, H = frame
    if 2 * radius + gap >= min(L, H):
        raise ConfigError(
            f"frame = {L:g}x{H:g}: smaller than a particle of diameter {2 * radius:g} "
            f"(plus the gap {gap:g})"
        )
    rng = np.random.default_rng(seed)
    centres = np.zeros((0, 2))
    drawn = 0
    while len(centres) < n:
        if drawn >= tries:
            raise ConfigError(
                f"particles = {n}: only {len(centres)} could be placed at radius {radius:g} "
                f"in the frame {L:g}x{H:g} after {tries} tries (area fraction too high)"
            )
        x = (rng.random(2) - 0.5) * np.array([L, H])
        drawn += 1
        if len(centres):
            d = np.linalg.norm(separation(x, centres, frame), axis=-1)
            if d.min() < 2 * radius + gap:
                continue
        centres = np.vstack([centres, x])
    return centres


def pair_forces(
    centres: npt.ArrayLike,
    radii: npt.ArrayLike,
    frame: tuple[float, float],
    shift: float,
    rho: float,
    eps: float,
) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """The pairs within reach and Glowinski et al.'s force between them, nearest images.

    Args: as :func:`repulsion`.

    Returns:
        ``(i, j, d_ij, F_ij)`` for every pair ``i < j`` closer than ``R_i + R_j
        + rho``: ``d_ij`` the nearest-image vector from ``j`` to ``i``, ``F_ij``
        the force on ``i`` (``-F_ij`` on ``j``).
    """
    x = np.asarray(centres, dtype=float)
    r = np.asarray(radii, dtype=float)
    out = []
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            d = separation(x[i], x[j], frame, shift)
            dist = float(np.linalg.norm(d))
            reach = r[i] + r[j] + rho
            if dist < reach:
                out.append((i, j, d, (reach - dist) ** 2 / eps * d / dist))
    return out


def repulsion(
    centres: npt.ArrayLike,
    radii: npt.ArrayLike,
    frame: tuple[float, float],
    shift: float,
    rho: float,
    eps: float,
) -> np.ndarray:
    """Glowinski et al.'s collision forces on each particle, nearest images.

    Args:
        centres: Shape ``(n, 2)``.
        radii: Shape ``(n,)``.
        frame: ``(L, H)``.
        shift: The frame's current shift.
        rho: Range of the force beyond contact.
        eps: Stiffness parameter (force ``~ rho^2 / eps`` at contact).

    Returns:
        Forces, shape ``(n, 2)``; they sum to zero.
    """
    x = np.asarray(centres, dtype=float)
    F = np.zeros_like(x)
    for i, j, _, f in pair_forces(x, radii, frame, shift, rho, eps):
        F[i] += f
        F[j] -= f
    return F
