"""Exact and pinhole projection: solver against independent ray traces, visibility, eq. 5."""

import math

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole
from psvs_sim.optics import projection as proj
from psvs_sim.optics import kernel_terms
from psvs_sim.optics.config import N_RIGHT, N_SPLITTER
from psvs_sim.optics.mirrors import min_common_view_distance
from psvs_sim.optics.refraction import trace_plate


def reflect(p, d, normal, point):
    """Reflect the line p + t d in the plane through ``point`` with ``normal``: the hit point and new direction."""
    t = ((point - p) @ normal) / (d @ normal)
    hit = p + t * d
    return hit, d - 2 * (d @ normal) * normal


def scene_points(n=200, seed=0):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.3, 1.5, n)
    return np.column_stack([rng.uniform(-0.25, 0.25, n) * z, rng.uniform(-0.14, 0.14, n) * z, z])


def pixel_ray(c, uv):
    return np.array([(uv[0] - c.K[0, 2]) / c.f_px, (uv[1] - c.K[1, 2]) / c.f_px, 1.0])


def distance_to_line(point, p, d):
    d = d / np.linalg.norm(d)
    r = point - p
    return np.linalg.norm(r - (r @ d) * d)


@pytest.mark.parametrize("case", [1, 2])
def test_exact_pixels_trace_back_through_the_physical_mirrors(case):
    """Independent truth: from the exact pixel, trace the real camera ray through the
    physical system -- plate (vector Snell), mirror (3), mirror (4) for the right view;
    splitter front face and mirror (2) for the left -- and it passes through the point."""
    c = PSVSConfig(case=case)
    pts = scene_points(60)
    ex = project_exact(c, pts)
    m1, m2, m3, m4 = c.mirrors
    worst = 0.0
    for i, P in enumerate(pts):
        d = pixel_ray(c, ex.uv[0, i])
        hit, d1 = reflect(np.zeros(3), d, N_SPLITTER, m1.centre)
        hit, d2 = reflect(hit, d1, N_SPLITTER, m2.centre)
        worst = max(worst, distance_to_line(P, hit, d2))
        d = pixel_ray(c, ex.uv[1, i])
        entry, exit_, _ = trace_plate(d[None], N_SPLITTER, c.plate_thickness_m, c.plate_index, m1.centre)
        hit, d3 = reflect(exit_[0], d / np.linalg.norm(d), N_RIGHT, m3.centre)
        hit, d4 = reflect(hit, d3, N_RIGHT, m4.centre)
        worst = max(worst, distance_to_line(P, hit, d4))
    assert worst < 1e-12


def test_left_view_is_exactly_the_pinhole_and_right_view_close_to_it():
    c = PSVSConfig()
    pts = scene_points()
    ex, ph = project_exact(c, pts), project_pinhole(c, pts)
    assert np.allclose(ex.uv[0], ph.uv[0], atol=1e-12, rtol=0)
    both = ex.visible[1] & ph.visible[1]
    gap = np.abs(ex.uv[1, both] - ph.uv[1, both]).max()
    assert 0.01 < gap < 0.5  # the astigmatic plate is not a pinhole (sub-pixel at >= 0.3 m)


@pytest.mark.parametrize("changes", [{"plate_thickness_m": 0.0}, {"plate_index": 1.0}])
def test_without_refraction_exact_equals_pinhole(changes):
    c = PSVSConfig(**changes)
    pts = scene_points()
    ex, ph = project_exact(c, pts), project_pinhole(c, pts)
    assert np.allclose(ex.uv, ph.uv, atol=1e-9, rtol=0)
    assert np.array_equal(ex.visible, ph.visible)


def test_visibility_flags():
    c = PSVSConfig()
    pts = np.array([
        [0.0, 0.0, 0.6],  # seen by both
        [0.0, 0.0, -0.2],  # behind the camera
        [0.0, 0.0, 0.1],  # inside the housing (in front of the camera, behind its front)
        [0.5, 0.0, 0.6],  # beyond the left view's right edge and the right view's too
        [0.0, 0.3, 0.6],  # below the image
    ])
    for pr in (project_exact(c, pts), project_pinhole(c, pts)):
        assert pr.uv.shape == (2, 5, 2) and pr.visible.shape == (2, 5)
        assert pr.visible[:, 0].all() and not pr.visible[:, 1:].any()
    ex = project_exact(c, pts)
    assert np.isnan(ex.uv[:, 1]).all() and np.isfinite(ex.uv[:, [0, 3, 4]]).all()
    assert np.isfinite(project_exact(c, pts[2]).uv).all()  # (3,) input; a ray exists, it is only hidden


def test_bad_points_are_rejected():
    c = PSVSConfig()
    for bad in ([0, 0], [[0, 0, 1, 1]], [[0, 0, np.nan]], "abc"):
        with pytest.raises(InvalidInputError, match="points_cam"):
            project_exact(c, bad)


def test_fast_visibility_shortcut_equals_the_full_aperture_test():
    """The default mirrors serve the whole image, so project_exact skips the per-face test;
    forcing the test on gives the same flags everywhere (on and off the image)."""
    c = PSVSConfig()
    assert c.projection_tables.faces is None
    forced = PSVSConfig()
    names = (kernel_terms.LEFT_FACES, kernel_terms.RIGHT_ENTRY_FACES, kernel_terms.RIGHT_EXIT_FACES)
    # the cached property's slot: this configuration's tables with the per-face test on
    forced.__dict__["projection_tables"] = forced.projection_tables._replace(
        faces=tuple(kernel_terms.faces(forced, n) for n in names))
    pts = scene_points(3000, seed=3)
    a, b = project_exact(c, pts), project_exact(forced, pts)
    assert np.array_equal(a.visible, b.visible) and 0.2 < a.visible.mean() < 0.9


def test_mirrors_sized_for_a_smaller_field_vignette_exactly_at_its_edge():
    """Mirrors sized by eq. 3 (no margin) for a field 2a smaller than the camera's: a point
    on the horizontal plane is seen by the left view exactly while |tan| <= tan a."""
    a = math.radians(8.0)
    c = PSVSConfig(fov_rad=2 * a, mirror_margin_m=0.0, plate_thickness_m=0.0)
    assert not proj.mirrors_serve_image(c) and proj.mirrors_serve_image(PSVSConfig())
    z = 0.6
    o1 = c.centres_m["left"]
    for sgn in (-1, 1):
        for eps, seen in ((-1e-7, True), (1e-7, False)):
            x = o1[0] + sgn * (math.tan(a) + eps) * (z - o1[2])
            assert project_exact(c, [x, 0.0, z]).visible[0, 0] == seen, (sgn, eps)
            assert project_pinhole(c, [x, 0.0, z]).visible[0, 0]  # still on the sensor


def test_eq5_is_where_an_axis_point_enters_both_views():
    """Without refraction, an on-axis point is in both views from exactly eq. 5's distance."""
    c = PSVSConfig(plate_thickness_m=0.0)
    # The sensor's edge is u = -0.5 / W - 0.5 and tan a = (W/2) / f, so eq. 5 uses the camera's a.
    z5 = min_common_view_distance(c.baseline_m, c.half_fov_rad)
    assert z5 == pytest.approx(0.2043125, abs=1e-7)
    near, far = project_exact(c, [[0, 0, z5 - 1e-9], [0, 0, z5 + 1e-9]])[1].T
    assert not near.any() and far.all()


def test_with_the_plate_the_common_view_starts_later():
    """With the 3 mm plate the right view's centre is shifted by (m', l'): an axis point
    enters the right view at (b/2 + m' + delta) / tan a + z_O2 (case 2: 13.5 mm beyond eq. 5)."""
    c = PSVSConfig()
    z5 = min_common_view_distance(c.baseline_m, c.half_fov_rad)
    o2 = c.centres_m["right"]
    z_model = o2[0] / math.tan(c.half_fov_rad) + o2[2]
    lo, hi = z5, z5 + 0.02
    for _ in range(60):  # bisection on the exact visibility in the right view
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if project_exact(c, [0, 0, mid]).visible[1, 0] else (mid, hi)
    assert project_exact(c, [0, 0, hi]).visible[:, 0].all()
    assert hi == pytest.approx(z_model, abs=0.5e-3)  # pinhole model vs exact: sub-millimetre
    assert 0.012 < hi - z5 < 0.015


def test_solver_converges_near_the_housing_and_far_off_axis():
    """Points just beyond the housing front and far outside the field of view (where the
    solver takes extra Newton steps) still get rays whose traced exit passes through them."""
    c = PSVSConfig(case=1)
    rng = np.random.default_rng(7)
    z = np.concatenate([rng.uniform(c.housing_front_m, 0.2, 300), rng.uniform(0.3, 3.0, 300)])
    lateral = np.concatenate([rng.uniform(-0.3, 0.3, 300), rng.uniform(-1.5, 1.5, 300)])
    pts = np.column_stack([lateral * z, rng.uniform(-0.5, 0.5, 600) * z, z])
    uv = project_exact(c, pts).uv[1]
    solved = np.isfinite(uv[:, 0])
    assert solved.mean() > 0.9
    assert _traced_miss(c, pts[solved], uv[solved]).max() < 1e-12


def _traced_miss(c, pts, uv):
    """Distance of each point from the exit line, out of the plate, of the real camera ray
    of its right-view pixel (vector Snell by refraction.trace_plate)."""
    q = pts - c.right_translation_m
    d = np.column_stack([(uv - c.K[:2, 2]) / c.f_px, np.ones(len(uv))])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    _, exit_, _ = trace_plate(d, N_SPLITTER, c.plate_thickness_m, c.plate_index, c.mirrors[0].centre)
    r = q - exit_
    return np.linalg.norm(r - (r * d).sum(1, keepdims=True) * d, axis=1)


def test_three_fixed_point_steps_and_one_newton_step_solve_every_point_beyond_the_housing(monkeypatch):
    """The solver's claim: beyond the housing front, in the field of view and far outside it
    (|x| up to 3 z), three fixed-point steps and one Newton step are exact; with the extra
    Newton steps switched off every point beyond the plate is still solved, to 1e-12 m."""
    c = PSVSConfig(case=1)
    rng = np.random.default_rng(2)
    z = rng.uniform(c.housing_front_m, 3.0, 3000)
    pts = np.column_stack([rng.uniform(-3, 3, 3000) * z, rng.uniform(-1, 1, 3000) * z, z])
    tab = c.projection_tables
    beyond = tab.n @ (pts.T - tab.t_right) > tab.dp  # x < -z is behind the 45-degree plate
    monkeypatch.setattr(proj, "_EXTRA_NEWTON_STEPS", 0)
    pr = project_exact(c, pts)
    uv = pr.uv[1]
    assert np.array_equal(np.isfinite(uv[:, 0]), beyond) and beyond.mean() > 0.6
    assert not pr.visible[1, ~beyond].any()  # no ray: not seen, though beyond the housing front
    assert _traced_miss(c, pts[beyond], uv[beyond]).max() < 1e-12


def test_points_between_the_plate_and_the_housing_need_the_extra_newton_steps(monkeypatch):
    """Inside the housing (hidden, but their pixels are still given) the first Newton step
    can be too large: the extra steps solve every point beyond the plate exactly, and without
    them some are left unsolved."""
    c = PSVSConfig(case=1)
    rng = np.random.default_rng(4)
    z = rng.uniform(0.0, c.housing_front_m, 4000)
    pts = np.column_stack([rng.uniform(-1, 1, 4000) * z, rng.uniform(-0.3, 0.3, 4000) * z, z])
    tab = c.projection_tables
    beyond = tab.n @ (pts.T - tab.t_right) > tab.dp
    uv = project_exact(c, pts).uv[1]
    assert np.array_equal(np.isfinite(uv[:, 0]), beyond) and 0.3 < beyond.mean() < 0.9
    assert _traced_miss(c, pts[beyond], uv[beyond]).max() < 1e-12
    monkeypatch.setattr(proj, "_EXTRA_NEWTON_STEPS", 0)
    assert 0 < (beyond & ~np.isfinite(project_exact(c, pts).uv[1][:, 0])).sum()


def test_a_point_straight_ahead_of_a_virtual_centre_is_on_the_principal_column():
    """P - O_view = (0, Y, Z): u = cx and v = cy + f Y / Z exactly, in both projections."""
    c = PSVSConfig(plate_thickness_m=0.0)
    for k, view in enumerate(("left", "right")):
        P = c.centres_m[view] + np.array([0.0, 0.02, 0.5])
        for pr in (project_pinhole(c, P), project_exact(c, P)):
            assert pr.uv[k, 0, 0] == c.K[0, 2]
            assert pr.uv[k, 0, 1] == pytest.approx(c.K[1, 2] + c.f_px * 0.02 / 0.5, rel=1e-14)


@pytest.mark.parametrize("case", [1, 2])
def test_pinhole_equals_opencv_with_the_virtual_centres(case):
    """The compiled pinhole projection against cv2.projectPoints of P - O_view (identity
    rotation, the shared K), its visibility against the sensor's edges and the housing front
    written out by hand, and the unchecked entry point against the checked one (bitwise)."""
    import cv2

    c = PSVSConfig(case=case, principal_point_px=(300.25, 250.75))
    rng = np.random.default_rng(11)
    pts = np.vstack([scene_points(300, seed=4) * [1.6, 1.6, 1.0],  # a third of them off the sensor
                     np.column_stack([rng.uniform(-0.1, 0.1, (40, 2)), rng.uniform(-0.3, 0.2, 40)])])  # behind, inside
    pr = project_pinhole(c, pts)
    for k, view in enumerate(("left", "right")):
        q = pts - c.centres_m[view]
        ahead = q[:, 2] > 0
        cv, _ = cv2.projectPoints(q[ahead].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), c.K, None)
        assert np.abs(pr.uv[k, ahead] - cv.reshape(-1, 2)).max() < 1e-9
        assert np.isnan(pr.uv[k, ~ahead]).all()
        u, v = pr.uv[k, :, 0], pr.uv[k, :, 1]
        on = ahead & (u >= -0.5) & (u <= c.width_px - 0.5) & (v >= -0.5) & (v <= c.height_px - 0.5)
        assert np.array_equal(pr.visible[k], on & (pts[:, 2] > c.housing_front_m))
        assert 50 < pr.visible[k].sum() < len(pts) - 50
    un = proj.project_pinhole_unchecked(c, pts)
    assert np.array_equal(un.uv, pr.uv, equal_nan=True) and np.array_equal(un.visible, pr.visible)


def test_ray_pixel_is_k_times_the_direction_and_the_sensor_includes_its_outer_edges():
    """ray_pixel against K d / (K d)_3 for a general K (skew, a last row that is not
    (0, 0, 1)); the on-sensor test includes its bounds -0.5 and u_hi, v_hi (binary fractions:
    f = 1024 and directions of k / 1024 land exactly on them); no ray is neither a pixel nor
    on the sensor."""
    K = np.array([[900.0, 3.0, 320.0], [2.0, 950.0, 240.0], [1e-4, -2e-4, 1.1]])
    rng = np.random.default_rng(5)
    for d in rng.uniform([-0.3, -0.3, 0.5], [0.3, 0.3, 2.0], (50, 3)):
        h = K @ d
        u, v, _ = proj.ray_pixel(K, d[0], d[1], d[2], True, 639.5, 479.5)
        assert (u, v) == pytest.approx((h[0] / h[2], h[1] / h[2]), rel=1e-13)
    E = np.array([[1024.0, 0.0, 0.5], [0.0, 1024.0, 0.5], [0.0, 0.0, 1.0]])  # u = 1024 dx / dz + 0.5
    on = lambda dx, dy: proj.ray_pixel(E, dx, dy, 1.0, True, 3.5, 2.5)[2]  # noqa: E731
    assert on(-1 / 1024, 0.0) and on(3 / 1024, 0.0) and on(0.0, -1 / 1024) and on(0.0, 2 / 1024)
    step = 2.0**-30
    assert not (on(-1 / 1024 - step, 0.0) or on(3 / 1024 + step, 0.0) or on(0.0, -1 / 1024 - step) or on(0.0, 2 / 1024 + step))
    assert not on(0.0, -1.1 / 1024)
    u, v, seen = proj.ray_pixel(E, 0.0, 0.0, 1.0, False, 3.5, 2.5)
    assert np.isnan(u) and np.isnan(v) and seen is False


def _right_view_clearance(c, uv):
    """Traced through the physical right view: the smallest margin (m, negative outside) by
    which the real camera ray of pixel ``uv`` stays inside the splitter's front face, the
    plate's back face (the splitter's rectangle one thickness along its normal), mirror (3)
    and mirror (4)."""
    m1, _, m3, m4 = c.mirrors
    d = pixel_ray(c, uv)
    d /= np.linalg.norm(d)
    entry, exit_, _ = trace_plate(d[None], N_SPLITTER, c.plate_thickness_m, c.plate_index, m1.centre)
    hit3, d3 = reflect(exit_[0], d, N_RIGHT, m3.centre)
    hit4, _ = reflect(hit3, d3, N_RIGHT, m4.centre)
    margins = []
    for hit, mr, centre in ((entry[0], m1, m1.centre), (exit_[0], m1, m1.centre + c.plate_thickness_m * N_SPLITTER),
                            (hit3, m3, m3.centre), (hit4, m4, m4.centre)):
        u = (hit - centre) @ mr.axis_u
        margins += [u - mr.u_min, mr.u_max - u, mr.half_height - abs(hit[1] - centre[1])]
    return min(margins)


def test_vignetting_of_the_right_view_is_where_its_traced_ray_leaves_a_face():
    """Mirrors sized for a 16-degree field, no margin, the 3 mm plate: along rows of scene
    points the right view's exact visibility ends (bisection to 1e-12 m) where the physically
    traced ray through plate, mirror (3) and mirror (4) touches a face's edge (1e-9 m)."""
    c = PSVSConfig(fov_rad=math.radians(16.0), mirror_margin_m=0.0)
    assert not proj.mirrors_serve_image(c)
    seen = lambda x, y, z: project_exact(c, [x, y, z]).visible[1, 0]  # noqa: E731
    edges = 0
    for y, z in ((0.0, 0.6), (0.05, 0.8), (-0.08, 1.2), (0.03, 0.5)):
        inside = c.centres_m["right"][0]
        for outside in (inside - 0.6 * z, inside + 0.6 * z):
            lo, hi = inside, outside
            assert seen(lo, y, z) and not seen(hi, y, z)
            while abs(hi - lo) > 1e-12:
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if seen(mid, y, z) else (lo, mid)
            uv = project_exact(c, [lo, y, z]).uv[1, 0]
            if -0.5 < uv[0] < c.width_px - 0.5 and -0.5 < uv[1] < c.height_px - 0.5:  # a face, not the sensor's edge
                assert abs(_right_view_clearance(c, uv)) < 1e-9, (y, z, outside)
                edges += 1
    assert edges >= 6


def test_the_housing_front_hides_what_lies_at_or_before_it():
    """A point straight ahead of the left virtual centre is on the sensor (u = cx); it is
    seen only strictly beyond the housing front, in both projections."""
    c = PSVSConfig()
    front, x = c.housing_front_m, c.centres_m["left"][0]
    pts = [[x, 0.0, front - 1e-3], [x, 0.0, front], [x, 0.0, np.nextafter(front, 1.0)]]
    for pr in (project_exact(c, pts), project_pinhole(c, pts)):
        assert np.all(np.abs(pr.uv[0, :, 0] - c.K[0, 2]) < 1e-9)
        assert pr.visible[0].tolist() == [False, False, True]


def test_a_point_on_a_virtual_cameras_plane_has_no_pixel():
    """Z = -b/2 is the left virtual camera's own plane (its centre (-b/2, 0, -b/2), rotation
    the identity, also with a lens model), Z = -0.2 lies behind it: no ray, NaN pixels, in
    every projection."""
    for c in (PSVSConfig(), PSVSConfig(lens_distortion=(-0.08, 0.1, 0.0, 0.0, 0.0)),
              PSVSConfig(lens_distortion=(-0.05, 0.0, 0.0, 0.0, 0.0))):
        for P in ([0.03, 0.01, c.centres_m["left"][2]], [0.03, 0.01, -0.2]):
            for pr in (project_exact(c, P), project_pinhole(c, P)):
                assert np.isnan(pr.uv[0, 0]).all() and not pr.visible[0, 0], (c.lens_distortion, P)


def test_a_point_on_the_plate_normal_through_the_unfolded_centre_is_the_normals_pixel():
    """Unfolded, q = t n (on the plate's normal through O) is reached by the ray along n
    itself (normal incidence, no refraction): its pixel is K n, u = cx + f, v = cy."""
    c = PSVSConfig()
    P = c.right_translation_m + 0.5 * N_SPLITTER
    u, v = project_exact(c, P).uv[1, 0]
    assert u == pytest.approx(c.K[0, 2] + c.f_px, rel=1e-12) and v == pytest.approx(c.K[1, 2], abs=1e-9)


@pytest.mark.parametrize("changes", [{}, {"lens_distortion": (-0.08, 0.1, 2e-4, -1e-4, 0.0), "sensor_tilt_rad": (1.5e-3, -1e-3)},
                                     {"mirror3_tilt_rad": (3e-4, -2e-4)}])
def test_a_point_is_seen_exactly_when_its_pixel_is_on_the_sensor(changes):
    """Points whose pixels sweep across each edge of the sensor in 0.05 px steps (drawn, with
    a lens and tilted sensor, built): each projection's visibility is its own pixel lying in
    -0.5 <= u <= W - 0.5, -0.5 <= v <= H - 0.5 (the mirrors serve the whole image)."""
    c = PSVSConfig(**changes)
    W, H, z = c.width_px, c.height_px, 0.8
    s = np.arange(-3.0, 3.0001, 0.05)
    px = np.vstack([np.column_stack([e + s, np.full(s.size, H / 2)]) for e in (-0.5, W - 0.5)]
                   + [np.column_stack([np.full(s.size, W / 2), e + s]) for e in (-0.5, H - 0.5)])
    Kinv = np.linalg.inv(c.K)
    for k, view in enumerate(("left", "right")):
        rays = (Kinv @ np.column_stack([px, np.ones(len(px))]).T).T
        pts = c.centres_m[view] + rays * (z - c.centres_m[view][2])
        for pr in (project_exact(c, pts), project_pinhole(c, pts)):
            u, v = pr.uv[k, :, 0], pr.uv[k, :, 1]
            on = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)
            assert np.array_equal(pr.visible[k], on), view
            assert 0.3 < on.mean() < 0.7  # the sweeps cross the edges
