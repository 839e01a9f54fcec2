"""The thesis' calibration experiment on the simulated prism sensor (Algorithm 1, Sec. 3.11-3.12,
Ch. 4, Sec. 5.1): the circle board at z = 600, 700, ..., 1200 mm under red, green and blue
LED light builds one look-up table per band; boards at depths between the planes (and
shifted by half a grid step, so that every circle falls between table circles) measure the
depth error per band and for the average of the three bands, for the thesis' scheme
(bilinear cells, z linear between planes) and for the two variants of
:class:`psvs_sim.experiments.lut.table.BandTable` (quadratic cells, 1/z between planes). The
error is explained from the table's density: on a board at a calibration depth shifted
by half a step, the in-plane interpolation residual of the disparity (px) divided by
the local slope dd/dz (px/mm) predicts the depth error. Writes ``tables.npz``,
``lut.json``, ``fig4_1.png`` (disparity against distance for three reference circles) and
sample images.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.experiments.lut.circle_grid import grids_from_image
from psvs_sim.experiments.lut.table import OK, STATUS_NAMES, average_bands, build_table, depth_errors, save_tables
from psvs_sim.experiments.prism.board import CircleGridBoard
from psvs_sim.experiments.prism.edge_width import edge_width_px
from psvs_sim.experiments.prism.geometry import (
    binocular_interval, critical_angle, tir_band_internal, tir_half_angle_air
)
from psvs_sim.experiments.prism.scenes import PrismScene
from psvs_sim.experiments.prism.spectra import BAND_NM, CHANNEL, Illumination
from psvs_sim.experiments.prism.views import PrismSensorConfig
from psvs_sim.fileio import atomic_write_figure, atomic_write_png, write_json_document
from psvs_sim.progress import note
from psvs_sim.sensor.effects import SensorEffects

BANDS = ("red", "green", "blue")



def matches(grids) -> tuple[list, np.ndarray, np.ndarray]:
    keys = sorted(set(grids.left) & set(grids.right))
    L = np.array([grids.left[k] for k in keys]).reshape(-1, 2)
    R = np.array([grids.right[k] for k in keys]).reshape(-1, 2)
    return keys, L, R


def prism_geometry(cfg: PrismSensorConfig, peaks_nm: dict = BAND_NM) -> dict:
    """Thesis Sec. 3.7 per band: critical angle, the TIR band (inside the glass, in air, on the
    sensor) and the binocular region's x interval at 600, 900 and 1200 mm."""
    p = cfg.prism
    hf = np.radians(cfg.hfov_deg / 2)
    out = {}
    for b in BANDS:
        lam = peaks_nm[b] * 1e-9
        n = p.index(lam)
        th = tir_half_angle_air(n, p.alpha)
        out[b] = {"index": n, "critical_angle_deg": float(np.degrees(critical_angle(n))),
                  "tir_band_inside_glass_deg": float(np.degrees(tir_band_internal(n, p.alpha))),
                  "tir_lost_field_in_air_deg": float(np.degrees(2 * th)),
                  "tir_band_width_px": float(2 * cfg.K[0, 0] * np.tan(th)),
                  "binocular_x_interval_mm": {f"{z}": [1e3 * v for v in binocular_interval(p, z / 1e3, hf, lam)]
                                              for z in (600, 900, 1200)}}
    return out


def edge_widths(cfg: PrismSensorConfig, peaks_nm: dict = BAND_NM) -> dict:
    """10-90 % widths (px) of a vertical and a horizontal edge 20 degrees off the axis at 800 mm,
    per LED band (in its own channel) and under white light (every channel)."""
    scene = PrismScene(cfg, board=None, edge=True)
    scene.place_at("edge", x_m=-0.3, z_m=0.8)
    u0 = int(cfg.width * 0.6)
    row = int(cfg.height * 0.42)

    def widths(illum):
        img = scene.render(illum).irradiance
        out = []
        for c in range(3):
            k = int(np.argmax(np.abs(np.diff(img[row, u0:, c])))) + u0
            out.append(edge_width_px(img[row, k - 20 : k + 21, c]))
        col = img[:, min(k + 20, cfg.width - 1), 0]
        kv = int(np.argmax(np.abs(np.diff(col))))
        return out, edge_width_px(col[kv - 15 : kv + 16])

    res = {}
    for band in BANDS:
        w, _ = widths(Illumination.band(band, peaks_nm[band]))
        res[f"{band}_led_vertical_edge_px"] = w[CHANNEL[band]]
    w, wh = widths(Illumination("white"))
    for band in BANDS:
        res[f"white_light_{band}_channel_vertical_edge_px"] = w[CHANNEL[band]]
    res["white_light_horizontal_edge_px"] = wh
    scene.close()
    return res


def run(out_dir, width: int = 960, height: int = 720, depths_mm=tuple(range(600, 1201, 100)),
        test_depths_mm=tuple(range(650, 1151, 100)), board: CircleGridBoard | None = None, seed: int = 0,
        prism=None, with_edges: bool = True, peaks_nm: dict | None = None) -> dict:
    """The experiment of the module docstring; ``peaks_nm`` {band: LED peak nm} (default 630/530/465)."""
    peaks_nm = dict(BAND_NM, **(peaks_nm or {}))
    out = Path(out_dir)
    board = board or CircleGridBoard(cols=25, rows=37, spacing_m=0.02, diameter_m=0.012, mark_diameter_m=0.005)
    kw = {} if prism is None else {"prism": prism}
    cfg = PrismSensorConfig(width, height, supersample=2.0, **kw)
    scene = PrismScene(cfg, board, effects=SensorEffects(), rng=np.random.default_rng(seed))
    zs = np.asarray(depths_mm, dtype=float) / 1e3
    grids = {b: [] for b in BANDS}
    for z in zs:
        scene.place_at("board", z_m=z)
        for b in BANDS:
            frame = scene.render(Illumination.band(b, peaks_nm[b]))
            if abs(z - zs[len(zs) // 2]) < 1e-9:
                atomic_write_png(out / f"calibration_{b}_{1e3 * z:.0f}mm.png", frame.image)
            grids[b].append(grids_from_image(frame.image, b))
        note("calibrate-lut", f"calibration board at {1e3 * z:.0f} mm: " + ", ".join(
            f"{b} {len(set(grids[b][-1].left) & set(grids[b][-1].right))} matched circles" for b in BANDS))
    tables = {b: build_table(b, zs, grids[b], (width, height)) for b in BANDS}
    save_tables(out / "tables.npz", tables, "prism")

    # test boards: between the planes and half a grid step aside; one on a plane, aside only
    s = board.spacing_m / 2
    tests = [(z / 1e3, s, s) for z in test_depths_mm] + [(zs[len(zs) // 2], s, s)]
    records = []
    for z, x, y in tests:
        scene.place_at("board", x_m=x, y_m=y, z_m=z)
        per = {}
        for b in BANDS:
            keys, L, R = matches(grids_from_image(scene.render(Illumination.band(b, peaks_nm[b])).image, b))
            per[b] = dict(zip(keys, zip(L, R)))
        records.append((z, per))
        note("calibrate-lut", f"test board at {1e3 * z:.0f} mm: " + ", ".join(f"{b} {len(per[b])}" for b in BANDS))
    scene.close()

    results = {}
    for interp, dint in [(i, d) for i in ("bilinear", "quadratic") for d in ("linear", "inverse")]:
        for t in tables.values():
            t.interpolation, t.depth_interpolation = interp, dint
        res = {b: {"z_true": [], "z": [], "status": []} for b in (*BANDS, "average")}
        on_plane = {b: [] for b in BANDS}
        for z, per in records:
            common = sorted(set.intersection(*(set(per[b]) for b in BANDS)))
            lks = []
            for b in BANDS:
                keys = sorted(per[b])
                L = np.array([per[b][k][0] for k in keys]).reshape(-1, 2)
                R = np.array([per[b][k][1] for k in keys]).reshape(-1, 2)
                lk = tables[b].lookup(L[:, 0], L[:, 1], R[:, 0] - L[:, 0])
                res[b]["z_true"] += [z] * len(keys)
                res[b]["z"] += list(lk.z_m)
                res[b]["status"] += list(lk.status)
                sel = [keys.index(k) for k in common]
                lks.append(type(lk)(lk.z_m[sel], lk.status[sel]))
                if abs(z - zs[len(zs) // 2]) < 1e-9:
                    kplane = len(zs) // 2
                    dk = tables[b].plane_disparity(kplane, L[:, 0], L[:, 1])
                    dk1 = tables[b].plane_disparity(kplane + 1, L[:, 0], L[:, 1])
                    on_plane[b] = ((R[:, 0] - L[:, 0]) - dk, (dk1 - dk) / ((zs[kplane + 1] - zs[kplane]) * 1e3))
            av = average_bands(lks)
            res["average"]["z_true"] += [z] * len(common)
            res["average"]["z"] += list(av.z_m)
            res["average"]["status"] += list(av.status)
        summary = {}
        for b, r in res.items():
            zt, ze, st = np.array(r["z_true"]), np.array(r["z"]), np.array(r["status"])
            between = ~np.isclose(zt, zs[len(zs) // 2])
            summary[b] = {"between_planes": depth_errors(ze[between], zt[between]),
                          "on_plane_between_circles": depth_errors(ze[~between], zt[~between]),
                          "by_depth_rms_mm": {f"{1e3 * z:.0f}": depth_errors(ze[np.isclose(zt, z)], zt[np.isclose(zt, z)]).get("rms_mm")
                                              for z in np.unique(zt)},
                          "flagged": {STATUS_NAMES[c]: int(np.sum(st == c)) for c in np.unique(st) if c != OK}}
            if b in on_plane and len(on_plane[b]):
                resid, slope = on_plane[b]
                g = np.isfinite(resid) & np.isfinite(slope)
                # the depth error a disparity error makes: in-plane residual / local slope dd/dz
                summary[b]["explained"] = {
                    "in_plane_interpolation_rms_px": float(np.sqrt(np.mean(resid[g] ** 2))),
                    "in_plane_interpolation_median_abs_px": float(np.median(np.abs(resid[g]))),
                    "disparity_slope_px_per_mm": float(np.median(np.abs(slope[g]))),
                    "predicted_depth_median_abs_mm": float(np.median(np.abs(resid[g] / slope[g])))}
        results[f"{interp}_{dint}_depth"] = summary
    for t in tables.values():
        t.interpolation, t.depth_interpolation = "bilinear", "linear"

    helps = {i: results[i]["average"]["between_planes"].get("rms_mm", np.inf)
             < min(results[i][b]["between_planes"].get("rms_mm", np.inf) for b in BANDS) for i in results}
    doc = {"sensor": "prism", "image_size_px": [width, height], "prism": cfg.prism.to_dict(),
           "bands_nm": {b: peaks_nm[b] for b in BANDS}, "board": {"spacing_mm": 1e3 * board.spacing_m,
           "diameter_mm": 1e3 * board.diameter_m, "cols": board.cols, "rows": board.rows},
           "calibration_depths_mm": list(depths_mm), "test_depths_mm": [1e3 * z for z, _, _ in tests],
           "table_circles": {b: int(len(t.ij)) for b, t in tables.items()},
           "depth_errors": results, "averaging_helps": helps}
    doc["prism_geometry"] = prism_geometry(cfg, peaks_nm)
    if with_edges:
        doc["edge_widths"] = edge_widths(PrismSensorConfig(width, height, supersample=2.0, **kw), peaks_nm)
    figure_4_1(out / "fig4_1.png", tables, peaks_nm)
    write_json_document(out / "lut.json", "psvs_sim.lut_report", 1,
                        {"depth": "mm", "error": "mm (rms/mean/max) and % of depth", "edge width": "px (10-90 %)"}, doc)
    return doc


def figure_4_1(path, tables, peaks_nm: dict = BAND_NM) -> None:
    """Fig. 4.1: disparity against distance of reference circles: centre, below and above it."""
    fig = Figure(figsize=(10, 3.6))
    refs = ((0, 0, "centre"), (0, 4, "below"), (0, -4, "above"))
    colours = {"red": "tab:red", "green": "tab:green", "blue": "tab:blue", "gray": "k"}
    for n, (i, j, name) in enumerate(refs):
        ax = fig.add_subplot(1, 3, n + 1)
        for b, t in tables.items():
            m = np.flatnonzero((t.ij[:, 0] == i) & (t.ij[:, 1] == j))
            if m.size:
                ax.plot(1e3 * t.z_m, t.d[:, m[0]], "o-", color=colours[b], label=f"{b} {peaks_nm[b]:.0f} nm" if b in peaks_nm else b)
        ax.set_title(f"circle ({i}, {j}): {name}")
        ax.set_xlabel("distance z (mm)")
        ax.set_ylabel("disparity u_R - u_L (px)")
        ax.grid(alpha=0.3)
    fig.axes[0].legend(fontsize=8)
    fig.tight_layout()
    atomic_write_figure(path, fig)


