"""The kernels' constants belong to the frozen configuration: derived once in its cached
properties, and no other module writes into it (issue 19)."""

import functools
import math

import numpy as np
import pytest

from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole, reconstruct
from psvs_sim.optics.kernel_terms import LEFT_FACES, RIGHT_EXIT_FACES, Faces, faces, through
from psvs_sim.optics.refraction import snell_angle
from psvs_sim.perception.pipeline import estimate_from_pixels


def _own_names() -> set[str]:
    fields = set(PSVSConfig.__dataclass_fields__)
    cached = {n for n, v in vars(PSVSConfig).items() if isinstance(v, functools.cached_property)}
    return fields | cached


def test_only_the_configuration_writes_into_itself():
    cfg = PSVSConfig()
    pts = np.array([[0.01, -0.02, 0.6], [0.0, 0.03, 0.55], [-0.03, 0.0, 0.58]])
    project_exact(cfg, pts)
    uv = project_pinhole(cfg, pts).uv
    reconstruct(cfg, uv[0], uv[1])
    estimate_from_pixels(cfg, uv)  # check, disparity range, candidate pairs, pose
    assert set(cfg.__dict__) <= _own_names(), sorted(set(cfg.__dict__) - _own_names())
    assert {"kernel_K", "pair_terms", "projection_tables"} <= set(cfg.__dict__)


def test_pair_terms_are_the_virtual_centres_of_each_case():
    for case in (1, 2):
        cfg = PSVSConfig(case=case)
        o1, o2 = cfg.centres_m["left"], cfg.centres_m["right"]
        f, cx, cy, b, B, l = cfg.pair_terms
        assert (f, (cx, cy), b) == (cfg.f_px, cfg.principal_point, cfg.baseline_m)
        # B: the right centre's x from the left centre's plane x = -b/2; l: its z above the left centre's
        assert np.isclose(B, o2[0] - o1[0]) and np.isclose(l, o2[2] - o1[2], atol=1e-15)
        assert (l == 0.0) == (case == 2)
    # built: the unfolded centres leave the drawing's planes, yet case 2's l stays 0 (B = b + m + l)
    f, cx, cy, b, B, l = (built := PSVSConfig.realistic(case=2)).pair_terms
    assert l == 0.0 and B == built.effective_baseline_m and built.centres_m["right"][2] != -b / 2


def test_kernel_K_is_a_contiguous_copy_of_K():
    cfg = PSVSConfig()
    assert np.array_equal(cfg.kernel_K, cfg.K) and cfg.kernel_K.flags.c_contiguous and cfg.kernel_K is not cfg.K
    assert not cfg.K.flags.writeable


def test_the_plate_constants_are_snells_for_the_optical_axis():
    """g_axis is tan(theta_r) of the optical axis (the plate solver's first guess): theta_i =
    45 deg for the drawing, the angle between the axis and the tilted plate normal for a
    built PSVS (eq. 9 by refraction.snell_angle); dp, n^2 and n^2 - 1 as configured."""
    for cfg, normal in ((PSVSConfig(plate_index=1.6), None), (PSVSConfig.realistic(splitter_tilt_rad=(0.02, -0.01)), "plate")):
        n = cfg.plate_index
        nrm = cfg.plate_normal if normal else cfg.mirrors[0].normal
        tab = cfg.projection_tables
        theta_i = math.acos(nrm[2])
        assert float(tab.g_axis) == pytest.approx(math.tan(snell_angle(theta_i, n)), rel=1e-14)
        assert np.array_equal(tab.n, nrm) and np.array_equal(tab.n_col, nrm.reshape(3, 1))
        assert float(tab.dp) == cfg.plate_thickness_built_m and float(tab.n2) == n * n and float(tab.n2m1) == n * n - 1.0
        assert np.array_equal(tab.centres, [cfg.centres_m["left"], cfg.centres_m["right"]])
        assert np.array_equal(tab.t_left[:, 0], cfg.left_translation_m) and np.array_equal(tab.t_right[:, 0], cfg.right_translation_m)
    built = PSVSConfig.realistic()
    assert PSVSConfig().projection_tables.unfold is None
    assert all(np.array_equal(a, built.unfolding[v]) for a, v in zip(built.projection_tables.unfold, ("left", "right")))
    assert not np.array_equal(built.plate_normal, built.mirrors[0].normal)


def _square_face():
    """One face by hand: the plane z = 1 (normal +z), u along +x from the centre (0, 0, 1),
    u in [-1, 2], |y| <= 0.5 (binary fractions: the edges are hit exactly)."""
    col = lambda x: np.array([[x]])  # noqa: E731
    return Faces(np.array([[0.0, 0.0, 1.0]]), col(1.0), np.array([[1.0, 0.0, 0.0]]), col(0.0), col(-1.0), col(2.0), col(0.5))


def test_through_is_inside_the_rectangle_edges_included_ahead_only():
    f = _square_face()
    # rays from the origin: t = 1, the hit is (dx, dy, 1)
    d = np.array([[-1.0, 2.0, 0.5, 0.5, 0.5, -1.0 - 2**-20, 2.0 + 2**-20, 0.5, 0.0],
                  [0.0, 0.0, 0.5, -0.5, 0.0, 0.0, 0.0, 0.5 + 2**-20, 0.0],
                  [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0]])
    expect = [True, True, True, True, True, False, False, False, False]  # the last: the plane lies behind
    assert through(f, np.zeros((3, d.shape[1])), d).tolist() == expect
    # slack 0.25 shrinks the rectangle to u in [-0.75, 1.75], |y| <= 0.25
    ds = np.array([[-0.75, 1.75, 0.0, -0.8, 1.8, 0.0], [0.0, 0.0, 0.25, 0.0, 0.0, 0.3], [1.0] * 6])
    assert through(f, np.zeros((3, 6)), ds, 0.25).tolist() == [True, True, True, False, False, False]
    # from an origin off the axis: o = (1, 0.25, 0.5), d = (0.5, 0.5, 1): t = 0.5, hit (1.25, 0.5, 1)
    o = np.array([[1.0], [0.25], [0.5]])
    assert through(f, o, np.array([[0.5], [0.5], [1.0]])).tolist() == [True]
    assert through(f, o, np.array([[0.5], [0.5 + 2**-20], [1.0]])).tolist() == [False]
    assert through(f, np.array([[0.5], [-0.25], [0.5]]), np.array([[-3.0], [0.0], [1.0]])).tolist() == [True]  # u = -1
    # an origin on the plane itself: t = 0 is not ahead
    assert through(f, np.array([[0.0], [0.0], [1.0]]), np.array([[0.0], [0.0], [1.0]])).tolist() == [False]


def test_each_face_crosses_the_real_axis_at_its_optical_path():
    """Unfolded, the real optical axis (0, 0, t) meets every face at Z = OB, at the origin of
    its u range (u = 0); the plate's back face one thickness further along the splitter's
    normal: at Z = OB + d / cos 45 deg."""
    cfg = PSVSConfig()
    by_name = {m.name: m for m in cfg.mirrors}
    names = LEFT_FACES + RIGHT_EXIT_FACES
    f = faces(cfg, names)
    z = np.array([0.0, 0.0, 1.0])
    for i, name in enumerate(names):
        mr = by_name["splitter" if name == "plate_back" else name]
        t = f.offset[i, 0] / (f.normal[i] @ z)
        expect = mr.ob + (mr.thickness / math.cos(math.pi / 4) if name == "plate_back" else 0.0)
        assert t == pytest.approx(expect, rel=1e-14), name
        if name != "plate_back":
            assert f.axis_u[i] @ (t * z) - f.u_centre[i, 0] == pytest.approx(0.0, abs=1e-16)
        assert (f.u_min[i, 0], f.u_max[i, 0], f.half_height[i, 0]) == (mr.u_min, mr.u_max, mr.half_height)
        assert np.array_equal(f.normal[i], mr.normal) and np.array_equal(f.axis_u[i], mr.axis_u)
    assert f.offset.shape == (len(names), 1) and f.u_centre.shape == (len(names), 1)
    # a name is matched by value: one built at run time (not the interned literal) is the same face
    back = faces(cfg, ("".join(["plate", "_back"]),))
    assert np.array_equal(back.offset, f.offset[names.index("plate_back"):][:1])


def _serves(**changes) -> bool:
    """Whether the projection tables report that the mirrors serve every pixel (faces None)."""
    return PSVSConfig(plate_thickness_m=0.0, **changes).projection_tables.faces is None


def test_mirrors_sized_for_the_image_serve_it_with_the_slack_as_margin():
    """Eqs. 2-3 size each mirror so that the rays of the image's outer edges (columns -0.5
    and W - 0.5, at +-a) end exactly on its ends: without a plate the mirrors serve the image
    once the margin reaches the 0.1 mm slack. An edge ray at tan t > tan a lands beyond the
    receding end of the faces of one view (the left edge: splitter and mirror (2); the right
    edge: mirrors (3) and (4)); on a 45-degree face through (0, 0, OB) its u is
    sqrt2 OB t / (1 - t), so the margin must grow by sqrt2 OB (t / (1 - t) - tan a / (1 - tan a))
    for the largest OB of that view: mirror (2)'s b/2 + Zs, mirror (4)'s b/2 + Z3."""
    slack = 1e-4
    assert not _serves(mirror_margin_m=slack * (1 - 1e-3)) and _serves(mirror_margin_m=slack * (1 + 1e-3))
    cfg = PSVSConfig(plate_thickness_m=0.0)
    tan_a, g = math.tan(cfg.system_half_fov_rad), lambda t: t / (1.0 - t)  # noqa: E731
    t = (cfg.width_px / 2 + 1) / cfg.f_px  # the edge one pixel further out
    for cx, ob in ((320.5, cfg.baseline_m / 2 + cfg.splitter_distance_m), (318.5, cfg.baseline_m / 2 + cfg.mirror3_distance_m)):
        need = slack + math.sqrt(2.0) * ob * (g(t) - g(tan_a))
        assert not _serves(mirror_margin_m=need * (1 - 1e-3), principal_point_px=(cx, 239.5)), cx
        assert _serves(mirror_margin_m=need * (1 + 1e-3), principal_point_px=(cx, 239.5)), cx


def test_the_image_top_or_bottom_edge_decides_when_the_principal_point_moves():
    """The mirrors' half height exceeds the corner rays' height on them (eq. 4's 2 OB tan a
    dominates here), so a higher principal point is served until the ray of the bottom
    corner, at (W - 0.5, H - 0.5), reaches a face's half height less the slack. On a
    45-degree face through (0, 0, OB), a ray (tx, ty, 1) with |tx| = tan a on the receding
    side hits at Z = OB / (1 - tan a), so Y = OB ty / (1 - tan a): the threshold is
    ty* = (1 - tan a) min over faces (h - slack) / OB, and cy* = H - 0.5 - f ty*; for the
    top corner's row, -0.5, lowering the principal point: cy* = f ty* - 0.5."""
    slack, margin = 1e-4, 2e-4
    cfg = PSVSConfig(plate_thickness_m=0.0, mirror_margin_m=margin)
    tan_a = math.tan(cfg.system_half_fov_rad)
    ty = (1.0 - tan_a) * min((mr.half_height - slack) / mr.ob for mr in cfg.mirrors)
    cy = cfg.height_px - 0.5 - cfg.f_px * ty
    assert 200.0 < cy < 239.5  # the vertical sizing has room: the threshold lies above the centre
    assert _serves(mirror_margin_m=margin, principal_point_px=(319.5, cy + 0.5))
    assert not _serves(mirror_margin_m=margin, principal_point_px=(319.5, cy - 0.5))
    cy = cfg.f_px * ty - 0.5
    assert _serves(mirror_margin_m=margin, principal_point_px=(319.5, cy - 0.5))
    assert not _serves(mirror_margin_m=margin, principal_point_px=(319.5, cy + 0.5))


def test_the_plate_displaces_the_transmitted_rays_past_mirrors_sized_for_rays_through_o():
    """Mirrors (3) and (4) are sized for rays through O, but the plate moves each transmitted
    ray sideways (eq. 10): the margin the mirrors need beyond the slack (1.25 mm for the 3 mm
    BK7 plate, by bisection) lies between the displacement of the axial ray, at 45 deg
    incidence (1.00 mm), and that of the field's edge ray, at 45 deg + a (1.40 mm)."""
    from psvs_sim.optics.refraction import lateral_displacement

    slack, cfg = 1e-4, PSVSConfig()
    m_axis = lateral_displacement(cfg.plate_thickness_m, math.pi / 4, cfg.plate_index)
    m_edge = lateral_displacement(cfg.plate_thickness_m, math.pi / 4 + cfg.system_half_fov_rad, cfg.plate_index)
    assert PSVSConfig(mirror_margin_m=slack + m_axis).projection_tables.faces is not None
    assert PSVSConfig(mirror_margin_m=slack + m_edge).projection_tables.faces is None
