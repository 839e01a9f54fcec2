"""How far the pinhole model of the refracting plate is from the exact projection.

The issue asks for exact projection -> reconstruction to 1e-9 m in case 2. That holds only
if the right view's exact projection is a pinhole, which a tilted plate is not (it is
astigmatic: sagittal and tangential foci 0.81 mm apart). Measured here instead, and
recorded: with the default 3 mm BK7 plate the 3-D error grows about linearly with depth,
0.42 mm at 400 mm to 1.2 mm at 1300 mm for the fitted centre, twice that with eq. 11.
With an ideally thin plate it is exact (test_reconstruction.py).
"""

import numpy as np
import pytest

from psvs_sim.optics import PSVSConfig
from psvs_sim.optics.model_error import pinhole_model_error


@pytest.fixture(scope="module")
def table():
    return {
        (case, model): pinhole_model_error(PSVSConfig(case=case, centre_model=model))
        for case in (1, 2) for model in ("fit", "eq11")
    }


def test_exact_projection_is_not_a_pinhole(table):
    for rows in table.values():
        for r in rows:
            assert r["points"] == 81
            assert r["max_error_m"] > 1e-4  # far above 1e-9: the astigmatic plate


def test_fitted_centre_beats_eq11_at_every_depth(table):
    for case in (1, 2):
        for fit, eq11 in zip(table[(case, "fit")], table[(case, "eq11")]):
            assert fit["max_error_m"] < 0.6 * eq11["max_error_m"]
            assert fit["rms_depth_error_m"] < 0.6 * eq11["rms_depth_error_m"]


def test_measured_model_error_over_the_working_depths(table):
    """Recorded figures (max 3-D error, metres) for 400 and 1300 mm; relative error ~1e-3."""
    fit2, eq2 = table[(2, "fit")], table[(2, "eq11")]
    assert [fit2[0]["z_m"], fit2[-1]["z_m"]] == [0.4, 1.3]
    assert fit2[0]["max_error_m"] == pytest.approx(0.42e-3, abs=0.03e-3)
    assert fit2[-1]["max_error_m"] == pytest.approx(1.16e-3, abs=0.05e-3)
    assert eq2[0]["max_error_m"] == pytest.approx(0.84e-3, abs=0.05e-3)
    assert eq2[-1]["max_error_m"] == pytest.approx(2.41e-3, abs=0.1e-3)
    for rows in table.values():
        rel = [r["max_error_m"] / r["z_m"] for r in rows]
        assert max(rel) < 2.5e-3
        # pixel disagreement of the right view falls as 1/Z (a fixed spread of ray origins)
        px = np.array([r["max_right_px"] for r in rows])
        z = np.array([r["z_m"] for r in rows])
        assert np.allclose(px * z, px[0] * z[0], rtol=0.1)
    # case 1 and case 2 differ little: the error is the plate's, not the construction's
    for a, b in zip(table[(1, "fit")], fit2):
        assert a["max_error_m"] == pytest.approx(b["max_error_m"], rel=0.05)


def test_command_prints_the_table_and_plots_it(tmp_path, capsys):
    import json

    from psvs_sim.optics.model_error import main

    assert main(["--plot", str(tmp_path / "err.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"case1_fit", "case1_eq11", "case2_fit", "case2_eq11"}
    assert out["case2_fit"][0]["z_mm"] == 400.0 and out["case2_fit"][0]["max_error_mm"] == pytest.approx(0.42, abs=0.03)
    assert (tmp_path / "err.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_exact_vertical_disparity_in_case2_is_small_but_not_zero():
    """Case 2 sets mirrors (3)-(4) b/2 + l apart; the plate's sagittal focus (0.99 mm, which
    decides vertical positions) differs from either l, so the exact projections keep a
    vertical disparity of a few tenths of a pixel at most (recorded figures)."""
    from psvs_sim.optics import project_exact
    from psvs_sim.optics.model_error import common_view_grid

    worst = {}
    for model in ("fit", "eq11"):
        c = PSVSConfig(case=2, centre_model=model)
        for z in (0.4, 1.3):
            ex = project_exact(c, common_view_grid(c, z, 9))
            worst[(model, z)] = np.abs(ex.uv[0, :, 1] - ex.uv[1, :, 1]).max()
    assert worst[("fit", 0.4)] == pytest.approx(0.234, abs=0.01)
    assert worst[("fit", 1.3)] == pytest.approx(0.096, abs=0.01)
    assert 0.02 < worst[("eq11", 0.4)] < 0.07 and worst[("eq11", 1.3)] < worst[("eq11", 0.4)]


@pytest.mark.parametrize("case, size, z", [(1, (640, 480), 0.7), (2, (640, 480), 0.7), (1, (639, 479), 0.7), (1, (640, 480), 0.21)])
def test_the_grid_spans_90_percent_of_the_common_view(case, size, z):
    """Stretched by 1/0.9 about its middle, the grid's extreme columns land exactly on the
    sensor's edges (u = -0.5 in the right view, u = W - 0.5 in the left view) and its extreme
    rows on v = -0.5 and H - 0.5 in the left view: independent of the grid's formulas, by
    the pinhole projection (itself tested against OpenCV)."""
    from psvs_sim.optics import project_pinhole
    from psvs_sim.optics.model_error import common_view_grid

    # an odd size too (W / 2 = 319.5), and 0.21 m: just beyond eq. 5's 0.204 m, where the shared x range lies
    # wholly right of the axis (the plate moves the right view by ~1.3 mm)
    c, n = PSVSConfig(case=case, width_px=size[0], height_px=size[1]), 5
    g = common_view_grid(c, z, n)
    assert g.shape == (n * n, 3) and np.all(g[:, 2] == z)
    assert common_view_grid(c, z).shape == (81, 3)  # 9 x 9 by default
    if z < 0.3:
        assert 0 < g[:, 0].min() < g[:, 0].max()
    assert len(np.unique(g[:, 0])) == n and len(np.unique(g[:, 1])) == n
    mid = np.array([(g[:, 0].min() + g[:, 0].max()) / 2, 0.0])
    assert g[:, 1].min() == pytest.approx(-g[:, 1].max(), abs=1e-15)
    stretched = lambda x, y: np.array([[mid[0] + (x - mid[0]) / 0.9, y / 0.9, z]])  # noqa: E731
    W, H = c.width_px, c.height_px
    assert project_pinhole(c, stretched(g[:, 0].max(), 0.0)).uv[0, 0, 0] == pytest.approx(W - 0.5, abs=1e-9)
    assert project_pinhole(c, stretched(g[:, 0].min(), 0.0)).uv[1, 0, 0] == pytest.approx(-0.5, abs=1e-9)
    assert project_pinhole(c, stretched(mid[0], g[:, 1].max())).uv[0, 0, 1] == pytest.approx(H - 0.5, abs=1e-9)
    assert project_pinhole(c, stretched(mid[0], g[:, 1].min())).uv[0, 0, 1] == pytest.approx(-0.5, abs=1e-9)


def test_the_figures_are_their_definitions():
    """Per depth, the figures as the docstring defines them, computed here from
    project_exact, reconstruct and project_pinhole: the largest 3-D and depth errors, the
    RMS depth error and the largest pixel difference of the right view."""
    from psvs_sim.optics import project_exact, project_pinhole, reconstruct
    from psvs_sim.optics.model_error import common_view_grid

    c = PSVSConfig(case=1)
    rows = pinhole_model_error(c, depths_m=(0.5, 0.9), n=4)
    assert [r["z_m"] for r in rows] == [0.5, 0.9]
    for r in rows:
        pts = common_view_grid(c, r["z_m"], 4)
        ex = project_exact(c, pts)
        err = reconstruct(c, ex.uv[0], ex.uv[1]) - pts
        assert r["points"] == 16 and ex.visible.all()
        assert r["max_error_m"] == np.linalg.norm(err, axis=1).max()
        assert r["max_depth_error_m"] == np.abs(err[:, 2]).max()
        assert r["rms_depth_error_m"] == pytest.approx(np.sqrt((err[:, 2] ** 2).mean()), rel=1e-15)
        assert r["max_right_px"] == np.abs(ex.uv[1] - project_pinhole(c, pts).uv[1]).max()
        assert r["rms_depth_error_m"] < r["max_depth_error_m"] < r["max_error_m"]


def test_the_command_prints_millimetres_of_the_same_table(table, capsys, tmp_path, monkeypatch):
    """Every field of the printed table is the metre table times 1000 (pixels as they are);
    without --plot no figure is made. The plot draws one line per case and centre model:
    circles and solid lines for the fitted centre, squares and dashes for eq. 11."""
    import json

    from psvs_sim.optics import model_error

    figures = []
    monkeypatch.setattr(model_error, "atomic_write_figure", lambda path, fig: figures.append(fig))
    assert model_error.main([]) == 0 and figures == []
    out = json.loads(capsys.readouterr().out)
    for case in (1, 2):
        for model in ("fit", "eq11"):
            for mm, m in zip(out[f"case{case}_{model}"], table[(case, model)], strict=True):
                assert mm["z_mm"] == pytest.approx(m["z_m"] * 1e3, rel=1e-15)
                for key in ("max_error", "max_depth_error", "rms_depth_error"):
                    assert mm[f"{key}_mm"] == pytest.approx(m[f"{key}_m"] * 1e3, rel=1e-12), key
                assert mm["max_right_px"] == pytest.approx(m["max_right_px"], rel=1e-12)
    model_error.plot(out, tmp_path / "x.png")
    (fig,) = figures
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert set(lines) == set(out)
    for name, ln in lines.items():
        assert (ln.get_marker(), ln.get_linestyle()) == (("o", "-") if "fit" in name else ("s", "--"))
        assert list(ln.get_xdata()) == [r["z_mm"] for r in out[name]] and list(ln.get_ydata()) == [r["max_error_mm"] for r in out[name]]
    assert ax.get_xlabel() == "depth Z (mm)" and ax.get_ylabel() == "largest 3-D error (mm)"


@pytest.mark.filterwarnings("ignore:'psvs_sim.optics.model_error' found in sys.modules:RuntimeWarning")  # runpy re-runs an imported module
def test_the_module_runs_as_a_command(capsys, monkeypatch):
    """``python -m psvs_sim.optics.model_error`` (run here by runpy as __main__) prints the
    table and exits 0; --help shows the docstring's first line."""
    import json
    import runpy
    import sys

    from psvs_sim.optics import model_error

    monkeypatch.setattr(sys, "argv", ["model_error"])
    with pytest.raises(SystemExit) as done:
        runpy.run_module("psvs_sim.optics.model_error", run_name="__main__")
    assert done.value.code == 0
    assert set(json.loads(capsys.readouterr().out)) == {"case1_fit", "case1_eq11", "case2_fit", "case2_eq11"}
    with pytest.raises(SystemExit):
        model_error.main(["--help"])
    assert model_error.__doc__.split("\n")[0] in " ".join(capsys.readouterr().out.split())
