"""The tolerance analysis: first-order sensitivities of the exact model against an analytic
value and against simulation, and ``psvs-sim tolerance``."""

import dataclasses
import json

import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.tolerance import DEPTHS_M, SCALARS, analyse, errors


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


def _scalar(name):
    return next(s for s in SCALARS if s.name == name)


#: SI per display unit, written out here rather than read from the Scalars under test
SI_PER_UNIT = {"mm": 1e-3, "mrad": 1e-3, "1": 1.0}


@pytest.mark.parametrize("name", ["mirror3_offset_m", "mirror2_tilt_rad about Y", "sensor_tilt_rad tau_x",
                                  "splitter_thickness_error_m", "lens_distortion k1"])
def test_a_row_is_its_definition_from_the_errors_of_the_built_psvs(rows, name):
    """The row restated from :func:`errors`: the central difference at h = |p| (p < 0, p > 0
    here), the first order S p and the simulated E(p) - E(0), in mm and degrees."""
    preset = PSVSConfig.realistic()
    drawing, s, z = preset.nominal(), _scalar(name), 0.5
    p, si = s.value(preset), SI_PER_UNIT[s.unit]
    E = lambda v: errors(s.set(drawing, v), z, drawing)  # noqa: E731
    S = (E(abs(p)) - E(-abs(p))) / (2 * abs(p))
    first, simulated = S * p, E(p) - errors(drawing, z, drawing)
    deg, norm = np.degrees, np.linalg.norm
    expected = {
        "unit": s.unit, "depth_mm": 500.0, "realistic_value": p / si,
        "depth_sensitivity_mm_per_unit": S[0] * si * 1e3,
        "depth_first_order_mm": first[0] * 1e3, "depth_simulated_mm": simulated[0] * 1e3,
        "pose_depth_sensitivity_mm_per_unit": S[3] * si * 1e3,
        "pose_depth_first_order_mm": first[3] * 1e3, "pose_depth_simulated_mm": simulated[3] * 1e3,
        "pose_translation_first_order_mm": norm(first[1:4]) * 1e3,
        "pose_translation_simulated_mm": norm(simulated[1:4]) * 1e3,
        "rotation_sensitivity_deg_per_unit": deg(norm(S[4:] * si)),
        "rotation_first_order_deg": deg(norm(first[4:])), "rotation_simulated_deg": deg(norm(simulated[4:])),
    }
    row = _row(rows, name, 500.0)
    for key, value in expected.items():
        assert row[key] == (value if isinstance(value, str) else pytest.approx(value, rel=1e-12, abs=1e-15)), key


def test_the_total_row_sums_the_first_orders_and_simulates_the_whole_preset(rows):
    preset = PSVSConfig.realistic()
    total = _row(rows, "total", 1300.0)
    parts = [r for r in rows if r["depth_mm"] == 1300.0 and r["tolerance"] != "total"]
    assert total["depth_first_order_mm"] == pytest.approx(sum(r["depth_first_order_mm"] for r in parts), rel=1e-12)
    assert total["pose_depth_first_order_mm"] == pytest.approx(sum(r["pose_depth_first_order_mm"] for r in parts),
                                                               rel=1e-12)
    simulated = errors(preset, 1.3) - errors(preset.nominal(), 1.3, preset.nominal())
    assert total["depth_simulated_mm"] == pytest.approx(simulated[0] * 1e3, rel=1e-12)
    assert total["realistic_value"] is None and total["depth_sensitivity_mm_per_unit"] is None


def test_the_drawing_measured_with_itself_errs_only_by_its_plate_model():
    """E(0): the beam splitter plate the paper's equations leave out; measured 0.044 mm in depth and
    0.028 mm in the target's translation at 0.9 m (bound 3x), and ``model`` defaults to the drawing."""
    drawing = PSVSConfig()
    e0 = errors(drawing, 0.9, drawing)
    assert abs(e0[0]) < 1.5e-4 and np.linalg.norm(e0[1:4]) < 1e-4 and np.linalg.norm(e0[4:]) < 3e-3
    preset = PSVSConfig.realistic()
    np.testing.assert_array_equal(errors(preset, 0.9), errors(preset, 0.9, preset.nominal()))


def test_the_steps_where_a_tolerance_is_zero_give_the_realistic_values_sensitivities(rows):
    """A second step: the ideal PSVS (every tolerance zero) differences each one with its step;
    the depth sensitivities agree with the realistic preset's (h = |p|) to 1e-3 (measured: 1e-4;
    the response is nearly linear). k3 is zero in both, so it is differenced at a tenth of its step."""
    ideal = {r["tolerance"]: r for r in analyse(PSVSConfig(), depths_m=(1.3,))}
    for r in rows:
        if r["depth_mm"] == 1300.0 and r["tolerance"] != "total":
            assert ideal[r["tolerance"]]["depth_sensitivity_mm_per_unit"] == pytest.approx(
                r["depth_sensitivity_mm_per_unit"], rel=1e-3, abs=1e-9), r["tolerance"]
    drawing, k3 = PSVSConfig(), _scalar("lens_distortion k3")
    h = 0.01
    S = (errors(k3.set(drawing, h), 1.3, drawing) - errors(k3.set(drawing, -h), 1.3, drawing)) / (2 * h)
    assert ideal["lens_distortion k3"]["depth_sensitivity_mm_per_unit"] == pytest.approx(S[0] * 1e3, rel=1e-2)


def test_the_default_depths_and_the_scalars_are_fixed():
    assert DEPTHS_M == (0.5, 0.7, 0.9, 1.1, 1.3)  # the 500-1300 mm of the module docstring and the README
    names = [s.name for s in SCALARS]
    assert len(set(names)) == len(names) == 19  # every scalar tolerance of PSVSConfig, once
    assert {"mirror2_offset_m", "mirror3_offset_m", "mirror4_offset_m", "sensor_tilt_rad tau_x",
            "sensor_tilt_rad tau_y", "lens_distortion k3"} <= set(names)
    with pytest.raises(dataclasses.FrozenInstanceError):
        SCALARS[0].step = 1.0
