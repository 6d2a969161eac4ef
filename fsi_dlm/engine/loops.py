# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The time loops of the engine: pseudo-time (the paper's), steady passes, physical time.

Pseudo-time (sections 4.2-4.3, eqs. 9 and 26-30): at each step the solid's
increments are solved for, added to the totals, the multiplier points move
with them; stop at ``t_c = |u_inc| / |u_inc^0| <= tol``. Steady mode solves
the fixed point directly in a few passes that move the points.

The fixed point does not depend on the pseudo-time step, only the path to it
does: a soft solid (a slender flap) contracts its increments by a fraction of
a percent per step at the paper's ``dt``. While ``t_c`` keeps falling, but so
slowly (its geometric mean contraction over :data:`GROWTH_WINDOW` steps at
one ``dt``) that reaching ``tol`` at that rate would take the run past
:data:`BUDGET_FRACTION` of ``max_steps``, the step is multiplied by
:data:`DT_GROWTH` (up to :data:`MAX_DT_FACTOR` times the given one), and the
log says so. A run that fits in its budget keeps its ``dt``: the paper's bar
(about 0.66 a step at ``dt = 1e-3``, 27 steps; 206 steps at ``dt = 1e-4``)
never triggers it, so its runs and the paper's dt study are unchanged.

Physical time (free solids: a particle in shear): the pseudo-time *is* the
time. The constraint is the paper's (solid velocity ``du / dt`` equals the
fluid velocity at the multiplier points, which move with the solid), the
geometry is explicit (points at the start of the step: first order in dt),
and the loop runs to ``t_end``. A step whose Newton iteration fails or
inverts an element is rejected and retried with half the step, at most
``MAX_HALVINGS`` times.
"""

import logging
import math
import time

from mpi4py import MPI

import numpy as np

from fsi_dlm.engine.result import Result

__all__ = [
    "BUDGET_FRACTION",
    "DT_GROWTH",
    "GROWTH_WINDOW",
    "MAX_DT_FACTOR",
    "MAX_HALVINGS",
    "advance",
    "krylov_rtol",
    "physical_time",
    "pseudo_time",
    "slow_contraction",
]

logger = logging.getLogger(__name__)

#: Halvings of the time step allowed for one step of a physical-time run.
MAX_HALVINGS = 5

#: Krylov tolerance of the last linear solve of a physical-time step (nothing corrects its
#: error later; with 1e-10 resumed and uninterrupted runs ended 3e-10 apart, with 1e-12
#: within the tests' 1e-10).
TIME_RTOL = 1e-12

#: Pseudo-time: the step grows while the steps projected to reach ``tol`` would take the
#: run past this fraction of ``max_steps``.
BUDGET_FRACTION = 0.5
#: Pseudo-time: steps at one dt over which the contraction is measured before the step grows.
GROWTH_WINDOW = 5
#: Pseudo-time: the factor of each growth of the step.
DT_GROWTH = 2.0
#: Pseudo-time: the largest step, as a multiple of the given ``dt``.
MAX_DT_FACTOR = 1.0e4


def krylov_rtol(tc: float) -> float:
    """Krylov tolerance of a pseudo-time step (or steady pass), from the previous t_c.

    The pseudo-time iteration corrects itself: the system of a step depends
    only on the accumulated displacement and pressure (prestress, geometry),
    so an inexact increment moves the path, not the fixed point. The solve
    need only be accurate relative to the increment, which shrinks like t_c:
    ``rtol = 1e-5 t_c``, within [1e-10, 1e-3]. A perturbation made at any step
    has decayed like t_c by the last one, so two runs that differ in their
    Krylov paths (say, one resumed from a checkpoint with a fresh
    factorisation) end within about ``1e-5 tol`` times the number of steps of
    each other. Measured with the extrapolated initial guess, dt = 1e-3,
    against refactorising every step: F(50x50)/S(5x25) 33 Krylov iterations
    in 28 steps (46 with ``1e-6 t_c``), profile within 6e-12;
    F(100x100)/S(10x50) 37, 7e-12; F(200x200)/S(20x100) 44, 9e-12. Steady
    passes use the same rule (F(50x50): 7 iterations in 3 passes, within
    1.2e-10 of refactorising every pass).
    """
    return float(np.clip(1e-5 * tc, 1e-10, 1e-3))


def _diff(a, b) -> float:
    d = a.x.petsc_vec.copy()
    d.axpy(-1.0, b.x.petsc_vec)
    n = d.norm()
    d.destroy()
    return n


def advance(solver, steady: bool) -> float:
    """Take the solution of a solve into the totals; the norm of the change."""
    norms = []
    for s in solver.solids:
        if s.nonlinear is not None:  # du: the increment (steady: total); dps: the total pressure
            norms.append(s.du.x.petsc_vec.norm() if not steady else _diff(s.du, s.u))
            if steady:
                s.du.x.petsc_vec.copy(s.u.x.petsc_vec)
            else:
                s.u.x.petsc_vec.axpy(1.0, s.du.x.petsc_vec)
            s.dps.x.petsc_vec.copy(s.ps.x.petsc_vec)
        elif steady:
            diff = s.du.x.petsc_vec.copy()
            diff.axpy(-1.0, s.u.x.petsc_vec)
            norms.append(diff.norm())
            diff.destroy()
            s.du.x.petsc_vec.copy(s.u.x.petsc_vec)
            s.dps.x.petsc_vec.copy(s.ps.x.petsc_vec)
        else:
            norms.append(s.du.x.petsc_vec.norm())
            s.u.x.petsc_vec.axpy(1.0, s.du.x.petsc_vec)
            s.ps.x.petsc_vec.axpy(1.0, s.dps.x.petsc_vec)
        s.u.x.scatter_forward()
        s.ps.x.scatter_forward()
    return float(norms[0] if len(norms) == 1 else np.linalg.norm(norms))


def _state_functions(solver) -> list:
    """The functions of a pseudo-time state: fluid, solids, polymer."""
    out = [solver.v, solver.p]
    for s in solver.solids:
        out += [s.u, s.ps, s.du, s.dps, s.lam]
    polymer = getattr(solver, "polymer", None)
    if polymer is not None:
        out += [polymer.tau, polymer.G]
    return out


def _snapshot(solver) -> list[np.ndarray] | None:
    """Copies of the state's arrays if they are all finite (on every process), else None."""
    arrays = [f.x.array.copy() for f in _state_functions(solver)]
    finite = all(bool(np.isfinite(a).all()) for a in arrays)
    return arrays if solver.comm.allreduce(finite, op=MPI.LAND) else None


def _restore(solver, last_good) -> int | None:
    """Put back the state of ``last_good = (step, arrays)``; the step (None: nothing kept).

    After a divergence the written fields are then those of the last step that did not
    diverge (``solver.fields_step``), not the diverged ones.
    """
    if last_good is None or last_good[1] is None:
        return None
    step, arrays = last_good
    for f, a in zip(_state_functions(solver), arrays, strict=True):
        f.x.array[:] = a
    solver.fields_step = step
    return step


def slow_contraction(tcs: list[float], since: int, tol: float, max_steps: int) -> float | None:
    """The mean contraction of t_c per step if it is too slow for the step budget, else None.

    Args:
        tcs: t_c of every step so far.
        since: Steps taken before the current ``dt`` (its ratios alone count).
        tol: The loop's tolerance on t_c.
        max_steps: The loop's step budget.

    Returns:
        ``rate = (tcs[-1] / tcs[-1 - GROWTH_WINDOW]) ** (1 / GROWTH_WINDOW)`` when at
        least ``GROWTH_WINDOW`` steps were taken at the current ``dt``, t_c falls
        (``rate < 1``), and at that rate ``tol`` is reached only after
        ``BUDGET_FRACTION * max_steps`` steps in all; None otherwise.
    """
    at_dt = tcs[since:]
    if len(at_dt) <= GROWTH_WINDOW or at_dt[-1 - GROWTH_WINDOW] <= 0.0 or at_dt[-1] <= tol:
        return None
    rate = (at_dt[-1] / at_dt[-1 - GROWTH_WINDOW]) ** (1.0 / GROWTH_WINDOW)
    if not 0.0 < rate < 1.0:
        return None
    projected = len(tcs) + math.log(tol / at_dt[-1]) / math.log(rate)
    return float(rate) if projected > BUDGET_FRACTION * max_steps else None


def pseudo_time(solver, on_step=None, state: dict | None = None) -> Result:
    """Pseudo-time stepping (or the steady passes) to convergence: the paper's loop.

    Args:
        solver: The :class:`fsi_dlm.engine.solver.DLMSolver`.
        on_step: Called after every step with ``(solver, step, tc)``.
        state: Loop state from a checkpoint (``step``, ``tc``, ``ref_norm``, the
            pseudo-time step ``dt`` and the step ``dt_grown_at`` it was last grown
            at) to continue from; the totals must already be loaded.

    Returns:
        The outcome; on failure ``converged`` is False and ``reason`` says why.

    Note:
        Collective.
    """
    p = solver.params
    steady = p.steady
    tcs: list[float] = list(state["tc"]) if state else []
    ref_norm = state.get("ref_norm") if state else None
    step = int(state["step"]) if state else 0
    solver.ref_norm = ref_norm
    polymer = getattr(solver, "polymer", None)  # Oldroyd-B: its records name the pass
    last_good = None  # the state of the last pass that did not diverge: (step, arrays)
    dt = float(state.get("dt") or p.dt) if state else p.dt
    solver.dt_grown_at = int(state.get("dt_grown_at") or 0) if state else 0
    solver.dt_growth = list(state.get("dt_growth") or []) if state else []
    if dt != p.dt and not steady:
        solver.set_dt(dt)
    solver.dt_now = dt
    while step < p.max_steps:
        t0 = time.perf_counter()
        solver.update_coupling()
        solver.linear.set_rtol(krylov_rtol(tcs[-1] if tcs else 1.0))
        ratio = 0.0  # of the last two changes, for the initial guess
        if len(tcs) >= 2 and tcs[-2] > 0:
            ratio = float(np.clip(tcs[-1] / tcs[-2], 0.0, 1.0))
        if polymer is not None:
            polymer.set_when(**{"pass" if steady else "step": step + 1})
        solver.solve(steady, guess_ratio=ratio)
        change = advance(solver, steady)
        if ref_norm is None:
            ref_norm = change if change > 0 else 1.0
            solver.ref_norm = ref_norm
        tc = change / ref_norm
        tcs.append(tc)
        step += 1
        solver.step = step
        if solver.comm.rank == 0:
            logger.info(
                "%s %4d  t_c = %.3e  (%.2f s)",
                "pass" if steady else "step",
                step,
                tc,
                time.perf_counter() - t0,
            )
        if on_step is not None:
            on_step(solver, step, tc)
        if tc <= p.tol:
            return Result(True, step, tcs)
        if not np.isfinite(tc) or tc > 1e6:
            kept = _restore(solver, last_good)
            what = "pass" if steady else "step"
            return Result(
                False,
                step,
                tcs,
                f"diverged at {what} {step} (t_c = {tc:.3e})"
                + ("" if steady else "; use a smaller dt")
                + (f" (the fields kept are those of {what} {kept})" if kept is not None else ""),
            )
        last_good = (step, _snapshot(solver))
        if not steady:
            dt = _grow_if_slow(solver, tcs, dt, p.dt * MAX_DT_FACTOR)
    hint = "" if steady else ", or solve the steady state directly with --steady"
    return Result(
        False,
        step,
        tcs,
        f"not converged in max_steps = {p.max_steps} (last t_c = {tcs[-1]:.3e} > tol = "
        f"{p.tol:g}); raise --max-steps{'' if steady else ', raise --dt'}{hint}",
    )


def _grow_if_slow(solver, tcs: list[float], dt: float, dt_max: float) -> float:
    """The next pseudo-time step: ``dt``, or ``DT_GROWTH dt`` when t_c falls slowly.

    Records each growth in ``solver.dt_growth`` (``[step, dt]``) and ``solver.dt_now``.
    """
    p = solver.params
    rate = slow_contraction(tcs, solver.dt_grown_at, p.tol, p.max_steps)
    new = min(dt * DT_GROWTH, dt_max)
    if rate is None or new <= dt:
        return dt
    step = len(tcs)
    if solver.comm.rank == 0:
        logger.info(
            "pseudo-time: t_c falls by only %.4f a step over the last %d steps (too slow for "
            "max_steps = %d): dt %g -> %g",
            rate,
            GROWTH_WINDOW,
            p.max_steps,
            dt,
            new,
        )
    solver.set_dt(new)
    solver.dt_now = new
    solver.dt_grown_at = step
    solver.dt_growth.append([step, new])
    return new


def _solve_halving(solver, polymer, step: int, t: float, dt: float) -> tuple[float, str | None]:
    """Solve the physical-time step ``step + 1`` from ``t``, halving ``dt`` while it fails.

    At most ``MAX_HALVINGS`` times (the solver's ``dt`` follows).

    Returns:
        The ``dt`` of the solve, and None; or the last ``dt`` tried and why the step failed.
    """
    from fsi_dlm.engine.result import SolverError

    for halving in range(MAX_HALVINGS + 1):
        try:
            if polymer is not None:
                polymer.set_dt(dt)
                polymer.set_when(t=round(t + dt, 12))
            solver.solve(False)
            break
        except SolverError as e:
            if halving == MAX_HALVINGS:
                return dt, (
                    f"step {step + 1} at t = {t:.6g} failed with dt = {dt:g} after "
                    f"{MAX_HALVINGS} halvings: {e.reason}"
                )
            dt /= 2
            solver.set_dt(dt)
            if solver.comm.rank == 0:
                logger.warning("step %d rejected (%s): dt halved to %g", step + 1, e, dt)
    return dt, None


def physical_time(solver, on_step=None, state: dict | None = None, stop=None) -> Result:
    """Time steps of ``dt`` from ``t = 0`` (or the checkpoint's ``t``) to ``t_end``.

    ``t_c`` is still logged and passed to ``on_step`` (the displacement
    change of a step relative to the first one); it stops nothing.

    Args:
        solver: The :class:`fsi_dlm.engine.solver.DLMSolver`.
        on_step: Called after every step with ``(solver, step, tc)``.
        state: Loop state from a checkpoint (``step``, ``tc``, ``ref_norm``, ``t``, ``dt``).
        stop: Called after ``on_step`` with the solver; a reason ends the run as converged.

    Returns:
        ``converged`` when ``t_end`` is reached; otherwise ``reason`` says why.

    Note:
        Collective.
    """
    from fsi_dlm.engine.result import SolverError

    p = solver.params
    tcs: list[float] = list(state["tc"]) if state else []
    ref_norm = state.get("ref_norm") if state else None
    step = int(state["step"]) if state else 0
    t = float(state.get("t", step * p.dt)) if state else 0.0
    dt = float(state.get("dt", p.dt)) if state else p.dt
    solver.ref_norm, solver.t = ref_norm, t
    if solver.solids and dt != solver.solids[0].dt:
        solver.set_dt(dt)
    n_steps = step + max(0, math.ceil((p.t_end - t) / dt - 1e-9))
    solver.enable_schur()  # the fluid factorised once, the solids' Schur complement each step
    polymer = getattr(solver, "polymer", None)  # Oldroyd-B: a step of its stress too
    forces = getattr(solver.setup, "forces", None)
    while t < p.t_end - 1e-9 * dt:
        t0 = time.perf_counter()
        if forces is not None:  # the solids' external forces, from the start of the step
            try:
                forces.apply(solver)
            except SolverError as e:
                return Result(False, step, tcs, f"stopped at t = {t:.6g}: {e.reason}")
        solver.update_coupling()
        solver.linear.set_rtol(TIME_RTOL)
        if polymer is not None:
            polymer.begin_step()
        dt, failure = _solve_halving(solver, polymer, step, t, dt)
        if failure is not None:
            return Result(False, step, tcs, failure)
        change = advance(solver, False)
        if ref_norm is None:
            ref_norm = change if change > 0 else 1.0
            solver.ref_norm = ref_norm
        tc = change / ref_norm
        tcs.append(tc)
        step += 1
        t += dt
        solver.step, solver.t, solver.dt_now = step, t, dt
        if solver.comm.rank == 0:
            logger.info(
                "step %4d/%d  t = %.5g  t_c = %.3e  (%.2f s)",
                step,
                n_steps,
                t,
                tc,
                time.perf_counter() - t0,
            )
        if on_step is not None:
            on_step(solver, step, tc)
        if stop is not None and (why := stop(solver)):
            if solver.comm.rank == 0:
                logger.info("steady at t = %.5g: %s", t, why)
            return Result(True, step, tcs, why)
    return Result(True, step, tcs)
