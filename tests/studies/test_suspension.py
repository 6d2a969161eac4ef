"""``python -m fsi_dlm study suspension --quick``: the tiny version end to end.

References: the 2D dilute limit of rigid disks, ``eta_eff / eta = 1 + 2 phi``
(intrinsic viscosity 2; Brady, Int. J. Multiphase Flow 10, 1984); elastic disks
deform and align with the flow, so the effective viscosity falls with Ca;
the repulsion keeps the particles apart. Measured (quick, serial): slope 1.985
through the origin on 32 x 32 (phi = 0.019, 0.049); eta_eff 1.065 at Ca = 0.05,
1.027 at Ca = 0.2 (16 x 16, t = 0.2); 4 disks at phi = 0.2, closest gap 0.098;
frame part, 4 disks in the unit frame (seeds 0, 1) and 9 in the 1.5 x 1.5 frame: mean
eta_eff 1.556 and 1.589.
"""

import itertools
import json

from mpi4py import MPI

import pytest

from fsi_dlm.cli import main


def test_quick_suspension_study(tempdir):
    out = tempdir / "susp"
    args = ["study", "suspension", "--quick", "--quiet", "--output", str(out)]
    assert main(args) == 0
    record = json.loads((out / "suspension.json").read_text())
    fit = record["dilute"]["fit"]
    assert fit["slope_through_origin"] == pytest.approx(2.0, rel=0.05)
    assert record["ca"]["decreasing"]
    multi = record["multi"]
    assert multi["converged"] and multi["t_reached"] == pytest.approx(0.2)
    assert multi["closest_gap"] > 0.0
    assert multi["eta_eff_mean"] > 1.0 + 2 * 0.2  # above the dilute limit at phi = 0.2
    frame = record["frame"]
    assert frame["all_converged"]
    assert [(m["L"], m["N"], m["seeds"]) for m in frame["frames"]] == [(1.0, 4, 2), (1.5, 9, 1)]
    assert all(m["eta_eff_mean"] > 1.0 + 2 * 0.2 for m in frame["frames"])
    # one seed has no spread: null in the record (strict JSON), not NaN
    assert frame["frames"][0]["eta_eff_sem"] > 0.0 and frame["frames"][1]["eta_eff_sem"] is None
    assert "NaN" not in (out / "suspension.json").read_text()
    # the unit frame's seed 0 is the multi part's run, not a second one
    unit0 = next(r for r in frame["rows"] if r["L"] == 1.0 and r["seed"] == 0)
    assert unit0["eta_eff_mean"] == multi["eta_eff_mean"]
    assert len({r["id"] for r in record["cases"]}) == len(record["cases"])
    mesh = record["mesh"]["rows"]
    assert [r["fluid"] for r in mesh] == ["16x16", "24x24"]
    # the same disks on finer cells: finer polygons, closer to the nominal area fraction
    assert mesh[0]["phi_meshed"] < mesh[1]["phi_meshed"] < 0.2
    assert all(r["eta_eff"] > 1.0 + 2 * r["phi_meshed"] for r in mesh)
    assert mesh[1]["change_to_finest"] == 0.0
    if MPI.COMM_WORLD.rank == 0:
        names = ("dilute.png", "ca.png", "multi.png", "frame.png", "mesh.png", "dilute.csv")
        for name in (*names, "ca.csv", "frame.csv", "mesh.csv"):
            assert (out / f"suspension_{name}").stat().st_size > 0
    # a second call reads every case back
    assert main(args) == 0
    again = json.loads((out / "suspension.json").read_text())
    assert all(r["reused"] for r in again["cases"])
    assert again["dilute"]["fit"] == fit


def test_dilute_intrinsic_viscosity_of_elastic_disks():
    """The dilute theory: 2 in the rigid limit (the 2D Einstein coefficient), falling with Ca
    (the disk stretches and tilts towards the flow, so it resists the shear less)."""
    from fsi_dlm.studies.suspension_analysis import dilute_intrinsic_viscosity

    assert dilute_intrinsic_viscosity(1e-6) == pytest.approx(2.0, rel=1e-8)
    assert dilute_intrinsic_viscosity(1e-6, lam=0.0) == pytest.approx(2.0, rel=1e-8)
    values = [dilute_intrinsic_viscosity(ca) for ca in (0.01, 0.05, 0.1, 0.2, 0.4)]
    assert all(a > b for a, b in itertools.pairwise(values))


def test_cases_from_before_new_parameters_are_read_back():
    """A stored case that does not name a parameter added since (``shear-frame``'s
    ``sliding_pairing``, ``drift``) is the same case when the new one is at its default, and
    another case when it is not (or when the stored one names a parameter unknown now)."""
    from fsi_dlm.problems.parameters import Parameters
    from fsi_dlm.studies.runner import as_json, same_parameters

    def values(**kw):
        p = Parameters(problem="shear-frame", particles=16, area_fraction=0.2, **kw)
        return as_json(p.validate().to_dict())

    expected = values()
    old = {k: v for k, v in expected.items() if k not in ("sliding_pairing", "drift")}
    assert same_parameters(old, expected, "shear-frame")
    assert same_parameters(expected, expected, "shear-frame")
    assert not same_parameters(old, values(drift=0.5), "shear-frame")
    assert not same_parameters(old, values(sliding_pairing="nodal"), "shear-frame")
    assert not same_parameters({**expected, "gone": 1}, expected, "shear-frame")
    assert not same_parameters({**old, "seed": 3}, expected, "shear-frame")
    assert not same_parameters(None, expected, "shear-frame")
