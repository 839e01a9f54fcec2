"""The kernels' constants belong to the frozen configuration: derived once in its cached
properties, and no other module writes into it (issue 19)."""

import functools

import numpy as np

from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole, reconstruct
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
