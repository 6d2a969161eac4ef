# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
#       format_version: '1.5'
#       jupytext_version: 1.13.6
# ---

# # An elastic bar in a pressure-driven Stokes channel: the DLM/FD method
#
# This demo reproduces the base case of Myung, Hwang, Won, Ahn and Lee,
# "Finite element analysis of elastic solid/Stokes flow interaction
# problem", Korea-Australia Rheology Journal 19(4), 2007.
#
# Run it with
#
# ```
# mpirun -n 2 python demos/channel_bar.py
# ```
#
# ## Equations
#
# A Newtonian fluid (viscosity $\eta$) fills the channel
# $\Omega = [0, 1] \times [0, 1]$ and flows around an incompressible Hookean
# bar $P = [0.4, 0.6] \times [0, 0.5]$ pinned at $y = 0$:
#
# $$\nabla\cdot\sigma_f = 0,\quad \nabla\cdot v_f = 0,\quad
#   \sigma_f = -p_f I + 2\eta D(v_f) \quad\text{in } \Omega\setminus P,$$
# $$\nabla\cdot\sigma_s = 0,\quad \nabla\cdot u_s = 0,\quad
#   \sigma_s = -p_s I + 2\mu\varepsilon(u_s),\ \mu = E/3 \quad\text{in } P.$$
#
# The fluid sees a pressure drop $\Delta p$ (traction $\sigma_f n = -\Delta p\, n$
# at the inlet, none at the outlet) and no-slip on the walls.
#
# ## The fictitious-domain weak form
#
# The fluid mesh covers the whole channel, the bar included; the bar has its
# own, non-matching mesh. Lagrange multipliers $\lambda$ at the solid nodes
# (on the whole bar for the "D" sets, its boundary for the "B" sets) force the
# fluid to follow the solid: $v_f = u_s/\Delta t$ at each point, where
# $\Delta t$ is a pseudo-time step (eq. 9). Each step solves the 5 x 5 block
# system of eq. (29) with MUMPS; the bar then moves by the computed
# increment, and stepping stops when $|u^t|/|u^0| \le 10^{-5}$ (eq. 30).
#
# ## Implementation
#
# Everything is in the `fsi_dlm` package: UFL forms in `fsi_dlm.forms`,
# point location and basis tabulation in `fsi_dlm.fem.coupling`, the blocks in
# `fsi_dlm.fem.assembly` and the system of a step in `fsi_dlm.engine.step_system`, the
# solver in `fsi_dlm.engine.solver` and its pseudo-time loop in `fsi_dlm.engine.loops`.
# Here we run the base case through the same function the command line uses.

# +
import logging
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.problems import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.simulation.case import run_case, setup_logging

setup_logging()
comm = MPI.COMM_WORLD
params = Parameters(fluid=(50, 50), solid=(5, 25), set="D_V", dp=1.0, E=1e5, dt=1e-3).validate()
outdir = Path("results") / "channel_bar"
summary = run_case(params, outdir, comm)
# -

# ## Results
#
# The summary holds the displacement along the bar's left side (the paper's
# Fig. 2). We compare its top-left value with the body-fitted reference that
# ships with the package (an independent computation on a conforming mesh).

# +
ref = bodyfitted_base()
top = summary["top_left"]["du"]
err = top / ref["du"][-1] - 1.0
if comm.rank == 0:
    logging.getLogger("fsi_dlm").info(
        "summary: set %s, F(%dx%d)/S(%dx%d), %d pseudo-steps, top-left |u| = %.4e "
        "(body-fitted %.4e, %+.1f %%), force on bar (%.4f, %.4f), %.1f s on %d process(es); "
        "results in %s",
        params.set,
        *params.fluid,
        *params.solid,
        summary["steps"],
        top,
        ref["du"][-1],
        100 * err,
        *summary["force_on_bar"],
        summary["timings"]["total_s"],
        comm.size,
        outdir,
    )
# -

# Self-checks: the run converged, and the DLM/FD answer is within 10 % of the
# body-fitted one at this mesh (about -3 % is expected: the solid's Q1-P0
# resolution dominates the error at the paper's meshes, see the README's
# Verification section).

assert summary["converged"], summary["reason"]
np.testing.assert_allclose(top, ref["du"][-1], rtol=0.10)
