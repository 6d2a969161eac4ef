# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The periodic parts of the fluid: their pairings, the prolongation ``P``, the reduced blocks.

A :class:`PeriodicFluid` is built by :class:`fsi_dlm.physics.fluid.FluidBody`
when the fluid has :class:`fsi_dlm.spec.problem.Periodic` parts: it checks
them against the rectangle of the fluid mesh, pairs them
(:class:`fsi_dlm.fem.pairing.Pairing`), builds ``P``
(:class:`fsi_dlm.fem.periodic.PeriodicMap`) and replaces the fluid's blocks
and loads by the reduced ones; a sliding pair is paired anew as it moves
(:meth:`PeriodicFluid.set_time`). It also maps points beyond the periodic
sides to their images inside the box (:meth:`PeriodicFluid.wrap_points`).
"""

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

from dolfinx import fem
from fsi_dlm.errors import ConfigError
from fsi_dlm.fem.pairing import Pairing, trace_jump
from fsi_dlm.fem.periodic import PeriodicMap
from fsi_dlm.fem.sliding import SplitReduction
from fsi_dlm.spec import problem

__all__ = ["PeriodicFluid", "allreduce_array"]


class PeriodicFluid:
    """The periodic parts of a fluid: their pairings, ``P``, and the reduced blocks and loads.

    Built by :class:`fsi_dlm.physics.fluid.FluidBody` (after its blocks and
    loads are assembled): each :class:`fsi_dlm.spec.problem.Periodic` part and
    its :class:`~fsi_dlm.spec.problem.Paired` partner become a
    :class:`fsi_dlm.fem.pairing.Pairing` (the axis and the two coordinates read
    from their facets); the Dirichlet dofs of the fluid are the fixed nodes of
    the map, their values (``fluid.lift``) shared by the slaves that depend on
    them. The fluid's ``K_f, G_f, G_fT, b_v, b_p`` are replaced by the reduced
    ones and ``fluid.lift`` by the whole offset (Dirichlet values plus ``g``);
    the full ones are kept here.

    Args:
        fluid: The :class:`fsi_dlm.physics.fluid.FluidBody` whose parts these are.

    Raises:
        ConfigError: Parts that do not match (not opposite whole sides of the
            rectangle, an unknown or second partner, the image at the smaller
            coordinate), or a domain with periodic parts only and no
            ``mean_velocity``.

    Note:
        Collective.
    """

    def __init__(self, fluid):
        self.fluid = fl = fluid
        self._full = (fl.K_f, fl.G_f, fl.G_fT, fl.b_v, fl.b_p)
        self._dirichlet = None if fl.lift is None else fl.lift.x.array.copy()
        self._specs = self._pairings(fl.spec, [b for b in fl._periodic_parts])
        if not fl.bcs:
            raise ConfigError(
                "the fluid's parts are all periodic: its velocity is defined up to a constant; "
                "declare Fluid.mean_velocity"
            )
        bs = fl.V.dofmap.index_map_bs
        dofs = np.concatenate([bc.dof_indices()[0] for bc in fl.bcs])
        self._fixed = np.unique(dofs // bs).astype(np.int32)
        self.version = -1
        self._split: SplitReduction | None = None
        self.shifts: tuple[float, ...] | None = None
        self.pmap: PeriodicMap | None = None
        self.v_r: PETSc.Vec | None = None
        self.set_time(0.0)

    @staticmethod
    def _side(fl: problem.Fluid, b: problem.Boundary, tol: float) -> tuple[int, float, tuple]:
        """The axis and coordinate of a part that is one side of the box, and the side's extent."""
        msh = fl.mesh
        facets = fl.facet_tags.find(b.tag)
        msh.topology.create_connectivity(1, 0)
        f2v = msh.topology.connectivity(1, 0)
        verts = np.unique(np.concatenate([f2v.links(f) for f in facets])) if facets.size else []
        x = msh.geometry.x[np.asarray(verts, dtype=np.int32)][:, :2] if len(verts) else None
        comm = msh.comm
        lo = np.full(2, np.inf) if x is None else x.min(axis=0)
        hi = np.full(2, -np.inf) if x is None else x.max(axis=0)
        lo, hi = allreduce_array(comm, lo, MPI.MIN), allreduce_array(comm, hi, MPI.MAX)
        flat = [j for j in range(2) if np.isfinite(lo[j]) and hi[j] - lo[j] < tol]
        if len(flat) != 1:
            raise ConfigError(
                f"periodic part {b.name!r}: its facets do not lie on one side (a straight line "
                "x = const or y = const) of the fluid domain"
            )
        j = flat[0]
        return j, float(lo[j]), (float(lo[1 - j]), float(hi[1 - j]))

    def _pairings(self, spec: problem.Fluid, parts: list[problem.Boundary]) -> list:
        """``(axis, lo, hi, Periodic)`` of each pair, checked against the box."""
        msh = spec.mesh
        n = msh.geometry.index_map().size_local
        x = msh.geometry.x[:n, :2]
        comm = msh.comm
        box_lo = allreduce_array(comm, x.min(axis=0) if n else np.full(2, np.inf), MPI.MIN)
        box_hi = allreduce_array(comm, x.max(axis=0) if n else np.full(2, -np.inf), MPI.MAX)
        tol = 1e-9 * max(float(np.max(box_hi - box_lo)), 1.0)
        by_name = {b.name: b for b in parts}
        images = [b for b in parts if isinstance(b.condition, problem.Periodic)]
        partners = [b.condition.partner for b in images]
        paired = [b.name for b in parts if isinstance(b.condition, problem.Paired)]
        if sorted(partners) != sorted(paired) or len(set(partners)) != len(partners):
            raise ConfigError(
                f"periodic parts do not match: the partners named ({', '.join(partners) or 'none'})"
                f" must be the Paired parts ({', '.join(paired) or 'none'}), each once"
            )
        out = []
        for b in images:
            c = b.condition
            ja, ca, ta = self._side(spec, b, tol)
            jb, cb, tb = self._side(spec, by_name[c.partner], tol)
            whole = all(
                abs(t[0] - box_lo[1 - ja]) < tol and abs(t[1] - box_hi[1 - ja]) < tol
                for t in (ta, tb)
            )
            if ja != jb or not whole or abs(ca - box_hi[ja]) > tol or abs(cb - box_lo[ja]) > tol:
                raise ConfigError(
                    f"periodic parts {b.name!r} and {c.partner!r} do not match: they must be "
                    "whole opposite sides of the rectangular fluid domain, the periodic one at "
                    f"the larger coordinate (sides at {'xy'[ja]} = {ca:g} and {'xy'[jb]} = {cb:g})"
                )
            if c.pairing not in ("mortar", "nodal"):
                raise ConfigError(
                    f"periodic part {b.name!r}: pairing {c.pairing!r} must be 'mortar' or 'nodal'"
                )
            if c.jump is not None and len(c.jump) != msh.geometry.dim:
                raise ConfigError(f"periodic part {b.name!r}: jump {c.jump!r} must be a vector")
            out.append((ja, float(box_lo[ja]), float(box_hi[ja]), c))
        if len({o[0] for o in out}) != len(out):
            raise ConfigError("periodic parts: at most one pair per axis")
        for ax, _, _, c in out:
            if c.sliding and not any(o[0] != ax for o in out):
                raise ConfigError(
                    "periodic parts: a sliding pair needs the other pair of sides periodic too "
                    "(the period of its shift)"
                )
        return out

    @property
    def shear_rate(self) -> float | None:
        """The shear rate of a sliding frame: the top/bottom pair's jump over its distance."""
        for ax, lo, hi, c in self._specs:
            if ax == 1 and c.sliding and c.jump is not None:
                return float(c.jump[0]) / (hi - lo)
        return None

    def shift_at(self, t: float) -> tuple[float, ...]:
        """The tangential shift of every pair at time ``t`` (in ``[0, L)``)."""
        shifts = []
        for ax, _, _, c in self._specs:
            if not c.sliding:
                shifts.append(0.0)
                continue
            other = next(o for o in self._specs if o[0] != ax)
            period = other[2] - other[1]
            s = float(np.mod(c.shift + c.rate * t, period))
            shifts.append(0.0 if abs(s - period) < 1e-12 * period else s)
        return tuple(shifts)

    def set_time(self, t: float) -> bool:
        """Rebuild ``P`` and the reduced blocks if a sliding pair moved; whether they changed.

        Note:
            Collective.
        """
        shifts = self.shift_at(t)
        if shifts == self.shifts:
            return False
        fl = self.fluid
        pairings = [
            Pairing(
                ax,
                lo,
                hi,
                s,
                None if c.jump is None else tuple(c.jump),
                mortar=c.sliding and c.pairing == "mortar",
            )
            for (ax, lo, hi, c), s in zip(self._specs, shifts, strict=True)
        ]
        try:
            pmap = PeriodicMap(fl.V, pairings, fixed=self._fixed, fixed_values=self._dirichlet)
        except ValueError as e:
            raise ConfigError(f"periodic parts do not match: {e}") from None
        if self.pmap is not None:
            for obj in (self.pmap.P, self.pmap.g, fl.K_f, fl.G_f, fl.G_fT, fl.b_v, fl.b_p):
                obj.destroy()
        self.pmap, self.shifts = pmap, shifts
        K, G, GT, b_v, b_p = self._full
        fl.K_f = self._reduce_K(pmap)
        fl.G_f = PeriodicMap.reduce_rect(G, pmap, None)
        fl.G_fT = PeriodicMap.reduce_rect(GT, None, pmap)
        fl.b_v = pmap.reduce_rhs(K, b_v)
        fl.b_p = pmap.lift(GT, b_p)
        # the whole offset: the prescribed values on the fixed dofs, g on the slaves
        if fl.lift is None and pmap.has_offset:
            fl.lift = fem.Function(fl.V, name="prescribed_velocity")
        if fl.lift is not None:
            base = 0.0 if self._dirichlet is None else self._dirichlet
            fl.lift.x.array[:] = base + pmap.g_local
        if self.v_r is None:
            self.v_r = pmap.P.createVecRight()
            self.v_r.set(0.0)
        self.version += 1
        return True

    def sliding_jump(self, v: fem.Function, per_edge: int = 10) -> tuple[float, float]:
        """The largest jump of ``v`` across the sliding pair as last paired.

        At its image's nodes and at ``per_edge`` points inside each of its
        facets (:func:`fsi_dlm.fem.pairing.trace_jump`); ``(0, 0)`` without a
        sliding pair.

        Note:
            Collective.
        """
        for (ax, lo, hi, c), s in zip(self._specs, self.shifts, strict=True):
            if not c.sliding:
                continue
            other = next(o for o in self._specs if o[0] != ax)
            jump = None if c.jump is None else tuple(c.jump)
            return trace_jump(v, Pairing(ax, lo, hi, s, jump), (other[1], other[2]), per_edge)
        return 0.0, 0.0

    def wrap_points(self, x: npt.NDArray) -> tuple[npt.NDArray, npt.NDArray]:
        """The images inside the box of points ``(n, gdim)`` beyond its periodic sides.

        A point beyond the image side of a pair (``x_axis > hi``) moves by
        ``-(hi - lo)`` along the axis and by ``-s`` along the side (its sliding
        shift now); its velocity there is the image's plus the pair's jump
        (returned, ``(n, bs)``: ``v(x) = v(image) + jump``); beyond ``lo`` the
        inverse. A point may lie several periods out (a particle's own
        coordinates drift with the shear): it moves by the whole number of
        periods at once, the jump times that number. Repeated until every
        point is inside (a shift can carry a point across the other pair's sides).
        """
        x = np.array(x, dtype=float, copy=True)
        bs = self.fluid.V.dofmap.index_map_bs
        jump = np.zeros((x.shape[0], bs))
        size = max(max(hi - lo for _, lo, hi, _ in self._specs), 1.0)
        tol = 1e-12 * size
        for _ in range(8):
            changed = False
            for (ax, lo, hi, c), s in zip(self._specs, self.shifts, strict=True):
                J = np.zeros(bs) if c.jump is None else np.asarray(c.jump, dtype=float)
                t = 1 - ax
                period = hi - lo
                # periods to move back: k > 0 beyond hi (+ tol), k < 0 below lo (- tol)
                k = np.where(
                    x[:, ax] > hi + tol,
                    np.ceil((x[:, ax] - hi - tol) / period),
                    np.where(x[:, ax] < lo - tol, np.floor((x[:, ax] - lo + tol) / period), 0.0),
                )
                x[:, ax] -= k * period
                x[:, t] -= k * s
                jump += k[:, None] * J
                changed = changed or bool(np.any(k != 0))
            if not changed:
                return x, jump
        raise ValueError("points do not wrap into the periodic box")

    def _reduce_K(self, pmap: PeriodicMap) -> PETSc.Mat:
        """``P^T K P``; with a sliding pair only its changing rows are re-multiplied."""
        sliding = [(ax, hi) for ax, _, hi, c in self._specs if c.sliding]
        if not sliding:
            return pmap.reduce(self._full[0])
        if self._split is None:
            ax, hi = sliding[0]
            V = self.fluid.V
            n, bs = V.dofmap.index_map.size_local, V.dofmap.index_map_bs
            x = V.tabulate_dof_coordinates()[:n, ax]
            size = max(max(h - lo for _, lo, h, _ in self._specs), 1.0)
            on = np.repeat(np.abs(x - hi) < 1e-10 * size, bs)
            self._split = SplitReduction(self._full[0], on)
        return self._split.reduce(pmap)

    def expand(self, v: fem.Function) -> None:
        """``v = P v_r + g`` plus the prescribed values (owned and ghost dofs)."""
        fl = self.fluid
        x = self.pmap.P.createVecLeft()
        self.pmap.P.mult(self.v_r, x)
        n = x.getLocalSize()
        v.x.array[:n] = x.getArray(readonly=True)
        x.destroy()
        if fl.lift is not None:
            v.x.array[:n] += fl.lift.x.array[:n]
        v.x.scatter_forward()

    def reduce_coo(self, coo, side: str):
        """Triplets ``(rows, cols, vals)`` whose ``side`` index is on ``V``, through ``P``."""
        rows, cols, vals = coo
        if side == "rows":
            src, red, v = self.pmap.prolong_coo(rows, vals)
            return red, np.asarray(cols)[src], v
        src, red, v = self.pmap.prolong_coo(cols, vals)
        return np.asarray(rows)[src], red, v


def allreduce_array(comm: MPI.Comm, a: npt.NDArray, op: MPI.Op) -> npt.NDArray:
    """Elementwise ``op`` of a float array over all processes."""
    out = np.ascontiguousarray(a, dtype=float).copy()
    comm.Allreduce(MPI.IN_PLACE, out, op=op)
    return out
