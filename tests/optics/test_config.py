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
        ({"principal_point_px": (1.0,)}, r"principal_point_px must have shape \(2,\)"),
        ({"baseline_m": None}, "baseline_m must be a number"),
        ({"k": [0.5]}, "k must be a number"),
        ({"lens_distortion": (0.0, 0.0, 0.0, 0.0)}, r"lens_distortion must have shape \(5,\)"),
        ({"T_flange_cam": np.diag([1.0, 1.0, -1.0, 1.0])}, "T_flange_cam"),
        ({"fov_rad": math.radians(95.0)}, "fov_rad"),
        ({"focal_length_m": 0.002}, "field of view"),  # 116 deg: 45-degree mirrors cannot serve it
        ({"baseline_m": 0.02}, r"mirrors \(1\) and \(2\) sized .*2a=22\.25 deg overlap"),  # 2 atan(320 / 1627.6)
        ({"fov_rad": 1.2}, r"2a=68\.75 deg overlap"),  # a field below 90 deg passes its own check, not the layout's
        ({"mirror_margin_m": 10.5}, "mirror_margin_m must be at most 10"),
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
        "units.json": json.dumps({**doc, "units": {**doc["units"], "baseline_m": "mm"}}),
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(FileFormatError):
            PSVSConfig.load(tmp_path / name)
    with pytest.raises(FileFormatError, match=r"units\.baseline_m' must be 'm', got 'mm'"):
        PSVSConfig.load(tmp_path / "units.json")
    with pytest.raises(FileFormatError, match="no such file"):
        PSVSConfig.load(tmp_path / "missing.json")


def test_a_thicker_plate_as_built_is_the_drawing_of_that_thickness():
    """Without a tilt, a plate thicker than drawn shifts the right view's centre as a drawn
    plate of the built thickness would: the built fit and the drawing's fit agree."""
    for error in (1e-4, -1e-4):
        built = PSVSConfig(splitter_thickness_error_m=error)
        drawn = PSVSConfig(plate_thickness_m=0.003 + error)
        assert np.allclose(built.built_plate_shift_m, drawn.centre_shift_fit_m, rtol=0, atol=1e-15)
        assert np.allclose(built.plate_normal, drawn.mirrors[0].normal, rtol=0, atol=1e-15)
        assert not np.allclose(built.built_plate_shift_m, PSVSConfig().centre_shift_fit_m, rtol=0, atol=1e-7)


def test_built_centres_are_the_virtual_poses_translations_near_the_drawn_ones():
    """A built PSVS's centres are its virtual cameras' positions; the realistic tolerances
    (0.5 mrad x 0.1 m, 0.05 mm offsets, a 0.1 mm thicker plate) keep them within 0.5 mm of
    the drawing's."""
    built, drawn = PSVSConfig.realistic(), PSVSConfig()
    poses = built.virtual_camera_poses()
    for view in ("left", "right"):
        assert np.array_equal(built.centres_m[view], poses[view][:3, 3])
        assert 1e-6 < np.linalg.norm(built.centres_m[view] - drawn.centres_m[view]) < 5e-4, view


def test_the_bundled_built_scenario_is_the_realistic_preset():
    """paradigm1_built.json says it is PSVSConfig.realistic(): its record must be that preset."""
    from importlib.resources import files

    doc = json.loads((files("psvs_sim.scenario") / "bundled" / "paradigm1_built.json").read_text())
    assert PSVSConfig.from_dict(doc["scenario"]["psvs"]) == PSVSConfig.realistic()


def test_half_heights_follow_eq4_or_the_corner_rays():
    """Eq. 4 gives half a mirror's height as OB tan a; the corner rays, at (tan a, tan a H/W)
    on the receding side, reach Z = OB / (1 - tan a) and so Y = OB tan a (H / W) / (1 - tan a).
    For 640 x 480 eq. 4 is the larger (H/W = 0.75 < 1 - tan a); for a square sensor the corner.
    A configured field of view 2a sizes them instead of the camera's."""
    for w, h, fov in ((640, 480, None), (480, 480, None), (640, 480, 0.35)):
        c = PSVSConfig(width_px=w, height_px=h, fov_rad=fov)
        tan_a = math.tan(0.175 if fov else math.atan(w * c.pixel_pitch_m / (2 * c.focal_length_m)))
        for mr in c.mirrors:
            expect = mr.ob * tan_a * max(1.0, (h / w) / (1.0 - tan_a)) + c.mirror_margin_m
            assert mr.half_height == pytest.approx(expect, rel=1e-12), (w, fov, mr.name)


def _widest_tan_theta_r(c):
    """tan of the refraction angle in the plate of the widest ray, incident at 45 deg + a (Snell)."""
    return math.tan(math.asin(math.sin(math.pi / 4 + c.system_half_fov_rad) / c.plate_index))


def test_housing_front_is_the_foremost_mirror_end():
    """Each mirror's end furthest along its u axis toward the scene: the left mirrors' u_min
    end (u axis (1, 0, -1)/sqrt2), at Z = OB + (AB + ext)/sqrt2; the right mirrors' u_max end,
    at Z = Z_mirror + (AB + margin)/sqrt2, AB of eq. 2 at each mirror's OB."""
    from psvs_sim.optics.mirrors import mirror_segments

    c = PSVSConfig()
    a, mg, b2, dlt = c.system_half_fov_rad, c.mirror_margin_m, c.baseline_m / 2, c.l_fit_m
    tan_r = _widest_tan_theta_r(c)
    zs, z3 = c.splitter_distance_m, c.mirror3_distance_m
    ends = [zs + (mirror_segments(zs, a)[0] + mg + c.plate_thickness_m * tan_r) / math.sqrt(2),
            zs + (mirror_segments(zs + b2, a)[0] + mg) / math.sqrt(2),
            z3 + (mirror_segments(z3, a)[0] + mg) / math.sqrt(2),
            z3 + (mirror_segments(z3 + b2 + dlt, a)[0] + mg) / math.sqrt(2)]
    assert c.housing_front_m == pytest.approx(max(ends), rel=1e-12)


def _first_valid(field, lo, hi, message, **changes):
    """Bisection: the value of ``field`` between lo (which raises ``message``'s ConfigError)
    and hi (which does not; either side of lo) where that error stops, to 1e-12 m."""
    def fails(x):
        try:
            PSVSConfig(**{field: x}, **changes)
        except ConfigError as exc:
            return message in str(exc)
        return False

    assert fails(lo) and not fails(hi)
    while abs(hi - lo) > 1e-12:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if fails(mid) else (lo, mid)
    return hi


def test_mirror3_clears_the_plate_and_the_reflected_view_exactly_at_the_limits():
    """Mirror (3)'s near end, Z3 - (BC(Z3) + margin)/sqrt2 (BC of eq. 2, proportional to OB),
    must lie beyond the plate's back face: the splitter's far end at Zs + (AB + ext)/sqrt2
    plus the plate thickness d along the normal (d/sqrt2 in Z). And the reflected view's edge
    ray, from O1 at slope tan a, must pass mirror (3)'s inner end, X = -(BC + margin)/sqrt2,
    at the housing's front."""
    from psvs_sim.optics.mirrors import mirror_segments

    c = PSVSConfig()
    a, mg, d, zs = c.system_half_fov_rad, c.mirror_margin_m, c.plate_thickness_m, c.splitter_distance_m
    tan_r = _widest_tan_theta_r(c)
    beta = mirror_segments(1.0, a)[1]  # BC per metre of OB
    back = zs + (mirror_segments(zs, a)[0] + mg + d * tan_r + d) / math.sqrt(2)
    z3_min = (back + mg / math.sqrt(2)) / (1.0 - beta / math.sqrt(2))
    assert _first_valid("mirror3_distance_m", 0.04, 0.075, "overlaps the splitter") == pytest.approx(z3_min, abs=1e-10)

    z3 = _first_valid("mirror3_distance_m", 0.3, 0.075, "blocks the reflected view")  # lo, hi reversed: a maximum
    at = PSVSConfig(mirror3_distance_m=z3)
    o1 = at.centres_m["left"]
    edge_x = o1[0] + math.tan(a) * (at.housing_front_m - o1[2])
    assert edge_x == pytest.approx(-(beta * z3 + mg) / math.sqrt(2), abs=1e-10)


def test_messages_give_the_offending_figures():
    """The field of view of a 2 mm lens on the 6.4 mm sensor: 2 atan(3.2 / 2) = 115.99 deg; a
    k1 of -6 stops r (1 + k1 r^2) increasing at r = 1/sqrt(18) = 0.2357, inside the corner's
    normalised radius hypot(320, 240) / 1627.6 = 0.2458."""
    with pytest.raises(ConfigError, match=r"field of view 115\.99 deg"):
        PSVSConfig(focal_length_m=0.002)
    with pytest.raises(ConfigError, match=r"radius 0\.2357, inside the sensor's corner \(radius 0\.2458\)"):
        PSVSConfig(lens_distortion=(-6.0, 0.0, 0.0, 0.0, 0.0))
    # off centre the far corner decides: hypot(639.5 - 300, 479.5 - 200) / 1627.6 = 0.2702
    with pytest.raises(ConfigError, match=r"\(radius 0\.2702\)"):
        PSVSConfig(lens_distortion=(-6.0, 0.0, 0.0, 0.0, 0.0), principal_point_px=(300.0, 200.0))


@pytest.mark.parametrize("name", ["width_px", "height_px"])
def test_image_sizes_from_two_pixels(name):
    assert getattr(PSVSConfig(**{name: 2}) if name == "height_px" else PSVSConfig(height_px=2), "height_px") == 2
    for bad in (1, 0, -640, 100_001):
        with pytest.raises(ConfigError, match=rf"{name} must be an integer in \[2, 100000\]"):
            PSVSConfig(**{name: bad})


def test_a_rotated_camera_mount_is_a_rigid_transform():
    """A rotation's determinant is 1 only to rounding (0.9999999999999999 for 0.3 rad about Z):
    it is accepted, a reflection is not."""
    c, s = math.cos(0.3), math.sin(0.3)
    T = np.array([[c, -s, 0, 0.01], [s, c, 0, 0.0], [0, 0, 1, 0.1], [0, 0, 0, 1]])
    assert np.linalg.det(T[:3, :3]) < 1.0
    assert np.array_equal(PSVSConfig(T_flange_cam=T).T_flange_cam, T)


def _householder(n, p):
    """Reflection in the plane through p with unit normal n, written out: x -> x - 2 (n.x - n.p) n."""
    S = np.eye(4)
    S[:3, :3] -= 2.0 * np.outer(n, n)
    S[:3, 3] = 2.0 * (n @ p) * n
    return S


def test_built_views_unfold_through_planes_at_the_drawn_mirror_centres():
    """Each mirror as built turns about where the optical axis of its view meets it (Fig. 3's
    B: (0, 0, Zs), (-b/2, 0, Zs), (0, 0, Z3), (b/2 + delta, 0, Z3)), then moves along its
    nominal normal; the views unfold through those planes (left: splitter then mirror 2)."""
    from psvs_sim.optics.config import _U_RIGHT, _U_SPLITTER, N_RIGHT, N_SPLITTER
    from psvs_sim.optics.tolerances import tilted_normal

    tilts = dict(splitter_tilt_rad=(2e-4, 5e-4), mirror2_tilt_rad=(-3e-4, 6e-4), mirror3_tilt_rad=(4e-4, -5e-4),
                 mirror4_tilt_rad=(1e-4, 7e-4))
    c = PSVSConfig(**tilts, mirror2_offset_m=4e-5, mirror3_offset_m=-3e-5, mirror4_offset_m=2e-5)
    b2, zs, z3, dlt = c.baseline_m / 2, c.splitter_distance_m, c.mirror3_distance_m, c.right_mirror_offset_m
    plane = lambda n0, u, tilt, point, off: _householder(tilted_normal(n0, u, tilt), np.array(point) + off * n0)  # noqa: E731
    left = plane(N_SPLITTER, _U_SPLITTER, tilts["splitter_tilt_rad"], (0, 0, zs), 0.0) @ plane(
        N_SPLITTER, _U_SPLITTER, tilts["mirror2_tilt_rad"], (-b2, 0, zs), 4e-5)
    right = plane(N_RIGHT, _U_RIGHT, tilts["mirror3_tilt_rad"], (0, 0, z3), -3e-5) @ plane(
        N_RIGHT, _U_RIGHT, tilts["mirror4_tilt_rad"], (b2 + dlt, 0, z3), 2e-5)
    assert np.allclose(c.unfolding["left"], left, rtol=0, atol=1e-15)
    assert np.allclose(c.unfolding["right"], right, rtol=0, atol=1e-15)


def test_the_axis_points_must_land_on_the_sensor_to_its_outer_edges():
    """The common-view check: without a plate and with a 10 nm mirror offset (a built PSVS,
    virtually the drawing: centres (-+b/2, 0, -b/2)) the axis point at depth z lands at
    u = cx +- f (b/2) / (z + b/2), v = cy in the two views: the principal point may move
    until one of them, at the nearest depth 0.5 m, reaches the sensor's outer edge, -0.5 or
    W - 0.5 (H - 0.5), and not beyond."""
    c = PSVSConfig(plate_thickness_m=0.0)
    reach = c.f_px * (c.baseline_m / 2) / (0.5 + c.baseline_m / 2)
    cx_min, cx_max = -0.5 + reach, c.width_px - 0.5 - reach
    built = lambda cx, cy: c.replace(mirror2_offset_m=1e-8, principal_point_px=(cx, cy))  # noqa: E731
    for cx, cy in ((cx_min + 1e-3, 239.5), (cx_max - 1e-3, 239.5), (319.5, -0.5), (319.5, c.height_px - 0.5)):
        built(cx, cy)
    for cx, cy in ((cx_min - 1e-3, 239.5), (cx_max + 1e-3, 239.5), (319.5, -0.5 - 1e-9), (319.5, c.height_px - 0.5 + 1e-9)):
        with pytest.raises(ConfigError, match="no longer share a field of view"):
            built(cx, cy)


def test_the_fitted_centre_is_the_least_squares_point_of_the_grid_rays():
    """centre_shift_fit_m is where the exit rays of a 17 x 13 grid over the pixel centres
    (0..W-1, 0..H-1) meet best: the least-squares solution, by np.linalg.lstsq, of the stacked
    (I - u u^T)(x - p) = 0 of those lines; built_plate_shift_m likewise through the plate as
    built (tilted)."""
    from psvs_sim.optics.config import N_SPLITTER
    from psvs_sim.optics.refraction import trace_plate

    tilted = PSVSConfig(splitter_tilt_rad=(2e-3, -1e-3), principal_point_px=(310.0, 230.0))  # as thick as drawn
    for c, normal, thickness, fit in ((PSVSConfig(), N_SPLITTER, 0.003, "centre_shift_fit_m"),
                                      (PSVSConfig(principal_point_px=(300.0, 250.0)), N_SPLITTER, 0.003, "centre_shift_fit_m"),
                                      (tilted, tilted.plate_normal, 0.003, "built_plate_shift_m")):
        (cx, cy), f = c.principal_point, c.f_px
        u, v = np.meshgrid(np.linspace(0, c.width_px - 1, 17), np.linspace(0, c.height_px - 1, 13))
        rays = np.column_stack([(u.ravel() - cx) / f, (v.ravel() - cy) / f, np.ones(u.size)])
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        _, p, _ = trace_plate(rays, normal, thickness, c.plate_index, (0, 0, c.splitter_distance_m))
        P = np.eye(3) - rays[:, :, None] * rays[:, None, :]
        x = np.linalg.lstsq(P.reshape(-1, 3), np.einsum("nij,nj->ni", P, p).ravel(), rcond=None)[0]
        assert np.allclose(getattr(c, fit), x, rtol=0, atol=1e-13), fit
    assert np.abs(tilted.built_plate_shift_m - tilted.nominal().centre_shift_fit_m).max() > 1e-6


def test_a_built_psvs_keeps_the_configured_centre_model_for_a_plate_as_drawn():
    """Mirror tolerances alone leave the plate as drawn: its shift is eq. 10-11's (m, 0, l)
    under centre_model "eq11", the fit's under "fit"."""
    built = PSVSConfig(centre_model="eq11", mirror2_offset_m=1e-5)
    assert np.array_equal(built.built_plate_shift_m, [built.m_m, 0.0, built.l_m])
    fit = PSVSConfig(mirror2_offset_m=1e-5)
    assert np.array_equal(fit.built_plate_shift_m, [fit.centre_shift_fit_m[0], 0.0, fit.l_fit_m])
