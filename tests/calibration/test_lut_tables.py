"""Look-up tables Cp/Cz against an analytic two-view sensor: eight-neighbour lookups, the
interpolation error predicted from the table's density, flags instead of extrapolation,
band averaging and the table file."""

import numpy as np
import pytest

from psvs_sim.experiments.lut.table import (DEPTH_OUT_OF_RANGE, OK, OUTSIDE_REGION, BandTable, Lookup, average_bands,
                                      load_tables, save_tables)
from psvs_sim.errors import FileFormatError, InvalidInputError

F, C, B = 400.0, 40.0, 3000.0  # px, px, px*m: d(z) = C + B / z
SIZE = (640, 480)
Z = np.arange(0.6, 1.21, 0.1)
GRID = [(i, j) for j in range(-6, 7) for i in range(-6, 7)]


def project(x, y, z):
    uL = 320 + F * x / z
    vL = 240 + F * y / z
    return uL, vL, uL + C + B / z


def table(band="red", spacing=0.05):
    ij = np.array(GRID)
    x, y = ij[:, 0] * spacing, ij[:, 1] * spacing
    uL, vL, uR = (np.stack(a) for a in zip(*[project(x, y, z) for z in Z]))
    return BandTable(band, Z, ij, uL, vL, uR, vL.copy(), SIZE)


def test_lookup_on_the_table_points_is_exact():
    # (circles near the table's rim at 600 mm lie outside the 1200 mm plane's table: flagged)
    t = table()
    inner = np.all(np.abs(t.ij) <= 2, axis=1)
    for k, z in enumerate(Z):
        lk = t.lookup(t.uL[k, inner], t.vL[k, inner], t.d[k, inner])
        assert np.all(lk.status == OK)
        np.testing.assert_allclose(lk.z_m, z, atol=1e-9)


def test_between_planes_error_is_the_curvature_bound_of_the_table_density():
    # between planes z_k, z_k+1 the table interpolates z(d) = B / (d - C) linearly in d; the
    # error is at most z''/8 * (d_k+1 - d_k)^2 with z'' = 2 z^3 / B^2, i.e. (dz)^2 / (4 z)
    t = table()
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-0.12, 0.12, 400), rng.uniform(-0.12, 0.12, 400)
    z = rng.uniform(0.6, 1.2, 400)
    uL, vL, uR = project(x, y, z)
    lk = t.lookup(uL, vL, uR - uL)
    assert np.all(lk.status == OK)
    err = np.abs(lk.z_m - z)
    k = np.clip(np.searchsorted(Z, z) - 1, 0, len(Z) - 2)
    dd = B / Z[k] - B / Z[k + 1]
    bound = 2 * Z[k + 1] ** 3 / B**2 * dd**2 / 8
    assert np.all(err <= bound * 1.0001)
    assert err.max() > 0.5 * bound.max()  # the bound is the real size of the error, not a loose one
    assert 1e3 * bound.max() == pytest.approx(1e3 * 0.1**2 / (4 * 0.6), rel=0.3)  # about 4 mm for 100 mm planes


def test_no_extrapolation_without_a_flag():
    t = table()
    uL, vL, uR = project(np.array([0.0, 0.0, 2.0]), np.zeros(3), np.array([1.5, 0.5, 0.9]))
    lk = t.lookup(uL, vL, uR - uL)
    assert list(lk.status) == [DEPTH_OUT_OF_RANGE, DEPTH_OUT_OF_RANGE, OUTSIDE_REGION]
    assert np.all(np.isnan(lk.z_m))
    with pytest.raises(InvalidInputError, match="depth_out_of_range"):
        lk.require_ok()
    with pytest.raises(InvalidInputError, match="finite"):
        t.lookup([np.nan], [1.0], [1.0])
    with pytest.raises(InvalidInputError, match="equal-length"):
        t.lookup([1.0, 2.0], [1.0], [1.0])


def test_average_bands_is_the_mean_and_keeps_flags():
    a = Lookup(np.array([1.0, 2.0, np.nan]), np.array([OK, OK, DEPTH_OUT_OF_RANGE], dtype=np.int8))
    b = Lookup(np.array([3.0, np.nan, 1.0]), np.array([OK, OUTSIDE_REGION, OK], dtype=np.int8))
    av = average_bands([a, b])
    assert av.z_m[0] == 2.0 and np.isnan(av.z_m[1]) and np.isnan(av.z_m[2])
    assert av.status[1] != OK and av.status[2] != OK


def test_quadratic_in_plane_interpolation_removes_curved_disparity_fields():
    # a disparity field curved across the image (the prism's) defeats the bilinear cell
    def curved(t):
        t.uR = t.uR + 2e-4 * (t.uL - 320.0) ** 2
        t.__post_init__()
        return t
    tb, tq = curved(table()), curved(table())
    tq.interpolation = "quadratic"
    tq.__post_init__()
    x, y, z = np.full(50, 0.025), np.linspace(-0.1, 0.1, 50), np.full(50, 0.9)
    uL, vL, uR = project(x, y, z)
    uR = uR + 2e-4 * (uL - 320.0) ** 2
    eb = np.abs(tb.lookup(uL, vL, uR - uL).z_m - z)
    eq = np.abs(tq.lookup(uL, vL, uR - uL).z_m - z)
    assert np.nanmax(eq) < 0.2 * np.nanmax(eb)


def test_table_file_round_trip_and_corrupt_files(tmp_path):
    tabs = {"red": table("red"), "blue": table("blue")}
    p = tmp_path / "tables.npz"
    save_tables(p, tabs, "prism")
    back, sensor = load_tables(p)
    assert sensor == "prism" and set(back) == {"red", "blue"}
    np.testing.assert_array_equal(back["red"].uL, tabs["red"].uL)
    np.testing.assert_allclose(back["blue"].z_m, Z)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(p.read_bytes()[:200])
    with pytest.raises(FileFormatError, match="not a readable NPZ"):
        load_tables(bad)
    from psvs_sim.fileio import atomic_write_npz
    atomic_write_npz(tmp_path / "short.npz", "psvs_sim.lut_tables", 1, {}, {"bands": np.array(["red"]), "sensor": np.array("prism"),
                     "image_size_px": np.array(SIZE), "red_z_mm": np.array([600.0, 700.0]), "red_ij": np.zeros((3, 2), int),
                     "red_uL_px": np.zeros((2, 2)), "red_vL_px": np.zeros((2, 3)), "red_uR_px": np.zeros((2, 3)), "red_vR_px": np.zeros((2, 3))})
    with pytest.raises(FileFormatError, match="uL must have shape"):
        load_tables(tmp_path / "short.npz")
    atomic_write_npz(tmp_path / "other.npz", "something_else", 1, {}, {"a": np.zeros(2)})
    with pytest.raises(FileFormatError, match="schema"):
        load_tables(tmp_path / "other.npz")


def test_build_table_refuses_a_depth_without_matches():
    from psvs_sim.experiments.lut.circle_grid import HalfGrids
    from psvs_sim.experiments.lut.table import build_table

    full = HalfGrids({(0, 0): (1.0, 2.0)}, {(0, 0): (5.0, 2.0)}, 100.0)
    empty = HalfGrids({(0, 0): (1.0, 2.0)}, {(1, 0): (5.0, 2.0)}, 100.0)
    with pytest.raises(InvalidInputError, match="700 mm: no circle found in both halves"):
        build_table("red", [0.6, 0.7], [full, empty], SIZE)
