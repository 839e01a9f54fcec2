"""PSVSConfig: defaults, derived geometry, validation, files."""

import json
import math

import numpy as np
import pytest

from psvs_sim.errors import ConfigError, FileFormatError
from psvs_sim.optics import PSVSConfig
from psvs_sim.optics.refraction import axial_shift_eq11, lateral_displacement


def test_defaults_and_intrinsics():
    c = PSVSConfig()
    assert c.f_px == pytest.approx(1627.6, rel=1e-12)
    assert c.principal_point == (319.5, 239.5)
    assert np.allclose(c.K, [[1627.6, 0, 319.5], [0, 1627.6, 239.5], [0, 0, 1]])
    assert math.degrees(2 * c.half_fov_rad) == pytest.approx(2 * math.degrees(math.atan(3.2 / 16.276)), rel=1e-12)
    assert c.case == 2 and c.centre_model == "fit" and c.k == 0.5 and c.baseline_m == 0.1
    assert np.allclose(c.T_flange_cam, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.1], [0, 0, 0, 1]])
    assert PSVSConfig(principal_point_px=(300, 200)).K[0, 2] == 300.0


def test_plate_figures_match_design_notes():
    c = PSVSConfig(plate_index=1.5)
    assert c.m_m == pytest.approx(0.98743e-3, abs=1e-8)
    assert c.l_m == pytest.approx(1.1339e-3, abs=1e-7)
    assert c.l_fit_m == pytest.approx(1.52e-3, abs=0.015e-3)  # "about 1.53 mm" in DESIGN.md
    assert abs(c.centre_shift_fit_m[1]) < 1e-15
    # BK7 default
    d = PSVSConfig()
    assert d.m_m == pytest.approx(lateral_displacement(0.003, math.pi / 4, 1.5168), rel=1e-15)
    assert d.l_m == pytest.approx(axial_shift_eq11(0.003, math.pi / 4, 1.5168), rel=1e-15)


def test_fitted_centre_minimises_distance_to_traced_rays():
    """The fitted centre is the least-squares point of the exit rays of the image's pixels:
    moving it in any direction increases the sum of squared ray distances."""
    from psvs_sim.optics.config import N_SPLITTER
    from psvs_sim.optics.refraction import trace_plate

    c = PSVSConfig()
    u, v = np.meshgrid(np.linspace(0, 639, 17), np.linspace(0, 479, 13))
    rays = np.column_stack([(u.ravel() - 319.5) / c.f_px, (v.ravel() - 239.5) / c.f_px, np.ones(u.size)])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    _, exit_, _ = trace_plate(rays, N_SPLITTER, c.plate_thickness_m, c.plate_index, (0, 0, 0.04))

    def cost(x):
        r = x - exit_
        return np.sum(r**2) - np.sum((r * rays).sum(1) ** 2)

    best = cost(c.centre_shift_fit_m)
    for step in np.vstack([np.eye(3), -np.eye(3)]) * 1e-6:
        assert cost(c.centre_shift_fit_m + step) > best
    assert cost(np.array([c.m_m, 0, c.l_m])) > best  # eq. 10/11's centre fits the rays worse


@pytest.mark.parametrize("model", ["fit", "eq11"])
def test_virtual_cameras_per_case(model):
    for case in (1, 2):
        c = PSVSConfig(case=case, centre_model=model)
        dx, dz = (c.m_m, c.l_m) if model == "eq11" else (c.centre_shift_fit_m[0], c.l_fit_m)
        poses = c.virtual_camera_poses()
        assert set(poses) == {"left", "right"}
        for T in poses.values():
            assert np.array_equal(T[:3, :3], np.eye(3)) and np.array_equal(T[3], [0, 0, 0, 1])
        assert np.allclose(poses["left"][:3, 3], [-0.05, 0, -0.05], atol=1e-15)
        if case == 1:
            assert np.allclose(poses["right"][:3, 3], [0.05 + dx, 0, -0.05 + dz], atol=1e-15)
            assert c.effective_baseline_m == pytest.approx(0.1 + dx, abs=1e-15)
        else:
            assert np.allclose(poses["right"][:3, 3], [0.05 + dx + dz, 0, -0.05], atol=1e-15)
            assert c.effective_baseline_m == pytest.approx(0.1 + dx + dz, abs=1e-15)


def test_thin_plate_gives_the_ideal_symmetric_pair():
    c = PSVSConfig(plate_thickness_m=0.0)
    assert c.m_m == 0.0 and c.l_m == 0.0 and np.allclose(c.centre_shift_fit_m, 0.0, atol=1e-15)
    assert np.allclose(c.centres_m["right"], [0.05, 0, -0.05], atol=1e-15)


def test_mirrors_are_sized_by_eq3_plus_margin():
    from psvs_sim.optics.mirrors import mirror_segments

    c = PSVSConfig(mirror_margin_m=0.0, plate_thickness_m=0.0)
    a = c.system_half_fov_rad
    for mr in c.mirrors:
        ab, bc = mirror_segments(mr.ob, a)
        assert mr.u_max - mr.u_min == pytest.approx(ab + bc, rel=1e-12), mr.name
        assert mr.half_height >= mr.ob * math.tan(a) - 1e-15  # eq. 4
    assert [m.ob for m in c.mirrors] == pytest.approx([0.04, 0.09, 0.075, 0.125])
    assert c.housing_front_m < c.min_common_view_m


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"baseline_m": -0.1}, "baseline_m"),
        ({"baseline_m": 0.0}, "baseline_m"),
        ({"plate_index": 0.9}, "plate_index"),
        ({"k": 0.0}, "k"),
        ({"k": 1.2}, "k"),
        ({"focal_length_m": float("nan")}, "focal_length_m"),
        ({"pixel_pitch_m": float("inf")}, "pixel_pitch_m"),
        ({"plate_thickness_m": -0.001}, "plate_thickness_m"),
        ({"plate_thickness_m": 1.5e308}, "plate_thickness_m"),  # found by the property tests: overflowed the layout
        ({"case": 3}, "case"),
        ({"centre_model": "paraxial"}, "centre_model"),
        ({"width_px": 640.5}, "width_px"),
        ({"principal_point_px": (1.0, float("nan"))}, "principal_point_px"),
        ({"T_flange_cam": np.diag([1.0, 1.0, -1.0, 1.0])}, "T_flange_cam"),
        ({"fov_rad": math.radians(95.0)}, "fov_rad"),
        ({"focal_length_m": 0.002}, "field of view"),  # 116 deg: 45-degree mirrors cannot serve it
        ({"baseline_m": 0.02}, "baseline_m"),  # mirrors (1) and (2) would overlap
        ({"mirror3_distance_m": 0.05}, "mirror3_distance_m"),  # overlaps the splitter
        ({"mirror3_distance_m": 0.3}, "mirror3_distance_m"),  # blocks the reflected view
    ],
)
def test_validation_names_the_field(changes, field):
    with pytest.raises(ConfigError, match=field):
        PSVSConfig(**changes)


def test_replace_validates_and_equality():
    c = PSVSConfig()
    assert c.replace(case=1).case == 1 and c.replace() == c
    assert hash(c.replace()) == hash(c) and c != c.replace(k=0.4)
    with pytest.raises(ConfigError, match="k"):
        c.replace(k=-1)
    with pytest.raises(ValueError):  # read-only: the frozen config cannot be changed through its arrays
        c.T_flange_cam[0, 3] = 1.0


def test_save_load_round_trip(tmp_path):
    c = PSVSConfig(case=1, centre_model="eq11", baseline_m=0.098, principal_point_px=(320.0, 240.0), fov_rad=0.35)
    path = c.save(tmp_path / "psvs.json")
    doc = json.loads(path.read_text())
    assert doc["schema"] == "psvs_sim.psvs_config" and doc["schema_version"] == 2 and doc["units"]["baseline_m"] == "m"
    assert doc["derived"]["centres_m"]["right"] == pytest.approx(c.centres_m["right"].tolist())
    back = PSVSConfig.load(path)
    assert back == c and np.array_equal(back.T_flange_cam, c.T_flange_cam)
    assert PSVSConfig.from_dict(c.to_dict()) == c


def test_bad_files_are_file_format_errors(tmp_path):
    good = PSVSConfig().save(tmp_path / "good.json")
    doc = json.loads(good.read_text())
    cases = {
        "corrupt.json": '{"schema": "psvs_sim.psvs_config", "schema_versi',
        "version.json": json.dumps({**doc, "schema_version": 3}),
        "schema.json": json.dumps({**doc, "schema": "psvs_sim.other"}),
        "noconfig.json": json.dumps({k: v for k, v in doc.items() if k != "config"}),
        "negative.json": json.dumps({**doc, "config": {**doc["config"], "baseline_m": -1}}),
        "unknown.json": json.dumps({**doc, "config": {**doc["config"], "mirror5": 1}}),
        "type.json": json.dumps({**doc, "config": {**doc["config"], "T_flange_cam": "identity"}}),
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(FileFormatError):
            PSVSConfig.load(tmp_path / name)
    with pytest.raises(FileFormatError, match="no such file"):
        PSVSConfig.load(tmp_path / "missing.json")
