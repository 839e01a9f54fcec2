"""The tolerance analysis: first-order sensitivities of the exact model against an analytic
value and against simulation, and ``psvs-sim tolerance``."""

import json

import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.tolerance import SCALARS, analyse


@pytest.fixture(scope="module")
def rows():
    return analyse(PSVSConfig.realistic(), depths_m=(0.5, 1.3))


def _row(rows, name, depth_mm):
    return next(r for r in rows if r["tolerance"] == name and r["depth_mm"] == depth_mm)


def test_a_mirror_yaw_costs_depth_as_its_turned_view_predicts(rows):
    """Mirror (2) turned by t about Y turns the left view by 2t about a point a = OB = 90 mm
    ahead of O1 along its axis (the mirror's centre): an axis point at depth Z' = z + b/2
    moves by f 2t (1 - a / Z') px, so its depth by Z'^2 2 (1 - a / Z') / B' per radian
    (B' the effective baseline): 4.93 mm/mrad at 0.5 m, 33.2 mm/mrad at 1.3 m."""
    c = PSVSConfig()
    for z in (0.5, 1.3):
        zp = z + c.baseline_m / 2
        predicted = zp**2 * 2 * (1 - 0.09 / zp) / c.effective_baseline_m  # m per rad = mm per mrad
        assert _row(rows, "mirror2_tilt_rad about Y", z * 1e3)["depth_sensitivity_mm_per_unit"] == pytest.approx(predicted, rel=0.01)


def test_first_order_agrees_with_simulation(rows):
    """Each tolerance alone at the realistic value, and the whole preset against the sum:
    the first-order depth error within 3 % (+ 3 um) of the simulated one (measured: within
    1.4 %, the Z^2 law's curvature; the tilts about a mirror's in-plane axis cost nothing
    to first order and 1.5 um at 1.3 m to second)."""
    for r in rows:
        assert abs(r["depth_first_order_mm"] - r["depth_simulated_mm"]) <= 0.03 * abs(r["depth_simulated_mm"]) + 3e-3, r
    assert len(rows) == 2 * (len(SCALARS) + 1)


def test_tilts_about_the_mirror_axis_cost_no_depth(rows):
    """Turning a mirror about its in-plane axis u tips its view out of the mirrors' plane:
    the rows move, the disparity does not (zero to first order), while the yaws cost
    millimetres at 1.3 m."""
    for m in ("splitter", "mirror2", "mirror3", "mirror4"):
        assert abs(_row(rows, f"{m}_tilt_rad about u", 1300.0)["depth_sensitivity_mm_per_unit"]) < 1e-6
        assert abs(_row(rows, f"{m}_tilt_rad about Y", 1300.0)["depth_sensitivity_mm_per_unit"]) > 20.0


def test_tolerance_command(tmp_path):
    assert main(["tolerance", "--out", str(tmp_path), "--depths-mm", "900"]) == 0
    doc = json.loads((tmp_path / "tolerance.json").read_text())
    assert doc["schema"] == "psvs_sim.tolerance" and doc["depths_mm"] == [900.0]
    assert doc["preset"]["mirror2_tilt_rad"] == [4e-4, -3e-4]
    assert (tmp_path / "tolerance.png").stat().st_size > 10_000
    assert len((tmp_path / "tolerance.csv").read_text().splitlines()) == len(SCALARS) + 2
    assert main(["tolerance", "--out", str(tmp_path / "x"), "--depths-mm", "50"]) == 2
    ideal = PSVSConfig().save(tmp_path / "ideal.json")
    assert main(["tolerance", "--out", str(tmp_path / "y"), "--config", str(ideal)]) == 2
