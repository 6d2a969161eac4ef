# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
#       format_version: '1.5'
#       jupytext_version: 1.13.6
# ---

# # A soft elastic ellipse turning in simple shear
#
# Run it with
#
# ```
# python demos/particle_in_shear.py
# mpirun -n 2 python demos/particle_in_shear.py
# ```
#
# (about 12 s on one core). The physics, the measured tables and the figures are in
# `docs/particles-record.md` (the guide: `docs/particles.md`); the whole study is
# `python -m fsi_dlm study particle`.
#
# ## The problem
#
# The built-in problem `shear-particle` is a closed box $[-1, 1] \times [-1/2, 1/2]$
# whose walls move at $\mp\gamma H/2$, with the Couette profile $u = (\gamma y, 0)$ on
# its sides. A free particle sits at its centre: here an ellipse of semi-axes
# $a = 0.15$, $b = a/1.5$, its major axis along the flow, made of an incompressible
# neo-Hookean solid (shear modulus $\mu = E/3$). The capillary number
# $\mathrm{Ca} = \eta\gamma/\mu = 0.1$ makes it soft: it turns and it deforms.
#
# Nothing pins the particle. The Lagrange multipliers over the solid make the fluid
# velocity equal the solid velocity $(u^{n+1} - u^n)/\Delta t$ at the solid nodes, which
# move with the solid after every step; so the run is in physical time, first order in
# $\Delta t$, with Newton's method for the finite-strain solid inside each step.
#
# A rigid ellipse in unbounded shear would turn at Jeffery's (1922) rate
# $\omega(\phi) = -\gamma (a^2 \sin^2\phi + b^2\cos^2\phi)/(a^2 + b^2)$: slowest,
# $-\gamma b^2/(a^2+b^2)$, when it lies along the flow as it does at $t = 0$.

# +
import fsi_dlm  # noqa: F401, I001  (first: the wheel stack loads before dolfinx, petsc4py)

import logging
import math
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fsi_dlm.problems import Parameters
from fsi_dlm.simulation.case import run_case, setup_logging

setup_logging(quiet=True)
comm = MPI.COMM_WORLD
log = logging.getLogger("fsi_dlm.demo")
log.setLevel(logging.INFO if comm.rank == 0 else logging.ERROR)
log.addHandler(logging.StreamHandler())
log.propagate = False

a, aspect, Ca = 0.15, 1.5, 0.1
params = Parameters.from_dict(
    {
        "problem": "shear-particle",
        "box": "2x1",
        "fluid": "48x24",
        "shape": "ellipse",
        "radius": a,
        "aspect": aspect,
        "angle": 0.0,
        "E": 3.0 / Ca,  # mu = E / 3, Ca = eta gamma / mu with eta = gamma = 1
        "dt": 0.02,
        "t_end": 2.5,
    }
)
outdir = Path("results") / "particle_in_shear"  # summary.json, particles.csv, config.toml
summary = run_case(params, outdir, comm, write_fields=False)
# -

# ## What the particle did
#
# `summary["particles"]` holds, after every step, the particle's centroid, area, the
# angle `theta` of the major axis of its second-moment ellipse, its Taylor deformation
# `D = (L - B)/(L + B)` and its mean rotation rate `omega` (the area-weighted curl of
# the solid velocity). The undeformed ellipse has `D = (a - b)/(a + b) = 0.2`.

# +
p = summary["particles"][0]
t, theta, D, omega, area = (np.asarray(p[k], float) for k in ("t", "theta", "D", "omega", "area"))
log.info("   t    theta (deg)     D      omega   area / area(0) - 1")
for k in range(0, len(t), 25):
    log.info(
        "%5.2f  %9.3f  %9.4f  %8.4f  %10.2e",
        t[k],
        math.degrees(theta[k]),
        D[k],
        omega[k],
        area[k] / area[0] - 1,
    )
r = aspect
jeffery0 = -1.0 / (1.0 + r * r)  # the rigid ellipse along the flow, unbounded
turned = float(np.sum(omega[1:] * np.diff(t)))  # the material's mean rotation
log.info(
    "the material turned by %.1f degrees (mean omega %.3f; a rigid ellipse along the flow, "
    "unbounded: %.3f), the shape's axis by %.1f degrees (up to %.1f on the way); "
    "%.1f s on %d process(es)",
    math.degrees(turned),
    turned / t[-1],
    jeffery0,
    math.degrees(theta[-1] - theta[0]),
    math.degrees(theta.max() - theta[0]),
    summary["timings"]["total_s"],
    comm.size,
)
# -

# The shape and the material do different things. At first the strain rate of the
# shear stretches the soft ellipse along the 45-degree diagonal, which tilts its long
# axis *against* the rotation (theta rises by about 5 degrees) while the material
# rotates at about $-0.3\gamma$, close to the rigid ellipse's slowest Jeffery rate: the
# material moves *through* the slowly changing shape. Then the vorticity wins: the long
# axis turns clockwise, faster and faster as it leaves the flow direction (Jeffery's
# rate is largest across the flow), and once it lies in the compressional quadrant
# (theta below 0) the flow squeezes the particle: $D$ falls well below its rest value
# 0.2. Over a longer time the particle keeps turning (the study's stiff ellipse runs a
# full turn; `docs/particles-record.md`).
#
# Self-checks: the run reached its end; the incompressible neo-Hookean solid keeps its
# area to the solver's tolerance; the material turns clockwise at every step, on
# average more slowly than the rigid ellipse's fastest rate; the long axis first tilts
# up, then turns clockwise by tens of degrees; the compressed particle is rounder than
# at rest.

assert summary["converged"], summary["reason"]
assert np.max(np.abs(area / area[0] - 1)) < 1e-8
assert np.all((omega[1:] < 0.0) & (omega[1:] > -1.0))
assert -r * r / (1 + r * r) < turned / t[-1] < 0.0
assert theta.max() > theta[0] + math.radians(2) and theta[-1] < theta[0] - math.radians(20)
assert 0.0 < D[-1] < 0.75 * D[0]
