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
