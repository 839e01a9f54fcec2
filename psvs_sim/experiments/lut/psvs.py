"""The thesis' model-free look-up-table calibration applied to the PSVS (issue 9, item 4).

The PSVS's two views (``ComplexCamera`` with ``views=True``, each with the monochrome
sensor's effects) see the circle board of the prism calibration at z = 600, ..., 1200 mm;
each view's circles are detected and indexed from the reference circle (Algorithm 2 without
the prism's split: the views are separate images), and one table ("gray" band) is built.
The table absorbs the beam splitter's refraction and any misalignment without a model.
On boards between the planes its depths are compared with the paper's analytic equations
(:func:`psvs_sim.optics.reconstruction.reconstruct`) on the same matches.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.lut.circle_grid import HalfGrids, detect_circles, index_grid
from psvs_sim.experiments.lut.prism import figure_4_1
from psvs_sim.experiments.lut.table import OK, STATUS_NAMES, build_table, depth_errors, save_tables
from psvs_sim.experiments.prism.board import CircleGridBoard
from psvs_sim.experiments.prism.scenes import add_circle_board
from psvs_sim.fileio import atomic_write_png, write_json_document
from psvs_sim.geometry import make_pose
from psvs_sim.optics import PSVSConfig, reconstruct
from psvs_sim.progress import note
from psvs_sim.sensor.bench_scene import BenchScene, build_bench_spec
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects

BAND = "gray"



def view_grid(view: np.ndarray, name: str) -> dict:
    det = detect_circles(np.asarray(view, dtype=np.float32))
    if len(det.centres) == 0:
        raise InvalidInputError(f"no circles detected in the PSVS {name} view")
    return index_grid(det.centres, det.reference)


def run(out_dir, depths_mm=tuple(range(600, 1201, 100)), test_depths_mm=tuple(range(650, 1151, 100)),
        board: CircleGridBoard | None = None, config=None, seed: int = 0) -> dict:
    out = Path(out_dir)
    config = config or PSVSConfig()
    board = board or CircleGridBoard(cols=41, rows=31, spacing_m=0.025, diameter_m=0.014, mark_diameter_m=0.006)
    spec = build_bench_spec(config)
    add_circle_board(spec, board, emission=0.1)  # the bench lights do the rest; white stays below full scale
    scene = BenchScene(config, spec=spec)
    cam = ComplexCamera(scene.model, config, effects=SensorEffects.noiseless())
    effects, rng = SensorEffects(), np.random.default_rng(seed)

    def capture(x, y, z):
        scene.place("board", make_pose(t=[x, y, z]))
        fr = cam.render(scene.data, views=True)
        views = [np.clip(np.rint(effects.apply(v.astype(np.float32), rng)), 0, 255).astype(np.uint8) for v in (fr.left, fr.right)]
        return views, fr.image

    zs = np.asarray(depths_mm, dtype=float) / 1e3
    grids = []
    for z in zs:
        (left, right), complex_image = capture(0.0, 0.0, z)
        if abs(z - zs[len(zs) // 2]) < 1e-9:
            atomic_write_png(out / f"psvs_views_{1e3 * z:.0f}mm.png", np.hstack([left, right]))
            atomic_write_png(out / f"psvs_complex_{1e3 * z:.0f}mm.png", complex_image)
        grids.append(HalfGrids(view_grid(left, "left"), view_grid(right, "right"), float("nan")))
        note("calibrate-lut psvs", f"calibration board at {1e3 * z:.0f} mm: {len(set(grids[-1].left) & set(grids[-1].right))} matched circles")
    table = build_table(BAND, zs, grids, (config.width_px, config.height_px))
    save_tables(out / "tables.npz", {BAND: table}, "psvs")

    s = board.spacing_m / 2
    variants = [(i, d) for i in ("bilinear", "quadratic") for d in ("linear", "inverse")]
    results = {f"lut_{i}_{d}_depth": {"z_true": [], "z": []} for i, d in variants}
    results["analytic"] = {"z_true": [], "z": []}
    flags = {}
    for zt in np.asarray(test_depths_mm, dtype=float) / 1e3:
        (left, right), _ = capture(s, s, zt)
        gl, gr = view_grid(left, "left"), view_grid(right, "right")
        keys = sorted(set(gl) & set(gr))
        L = np.array([gl[k] for k in keys]).reshape(-1, 2)
        R = np.array([gr[k] for k in keys]).reshape(-1, 2)
        for interp, dint in variants:
            table.interpolation, table.depth_interpolation = interp, dint
            lk = table.lookup(L[:, 0], L[:, 1], R[:, 0] - L[:, 0])
            name = f"lut_{interp}_{dint}_depth"
            results[name]["z_true"] += [zt] * len(keys)
            results[name]["z"] += list(lk.z_m)
            for c in np.unique(lk.status):
                if c != OK:
                    key = f"{name}_{STATUS_NAMES[c]}"
                    flags[key] = flags.get(key, 0) + int(np.sum(lk.status == c))
        table.interpolation, table.depth_interpolation = "bilinear", "linear"
        results["analytic"]["z_true"] += [zt] * len(keys)
        results["analytic"]["z"] += list(reconstruct(config, L, R)[:, 2])
        note("calibrate-lut psvs", f"test board at {1e3 * zt:.0f} mm: {len(keys)} matched circles")
    summary = {k: depth_errors(np.array(v["z"]), np.array(v["z_true"])) for k, v in results.items()}
    # the same matches for both methods: the analytic equations where the thesis' table has a depth
    have = np.isfinite(np.array(results["lut_bilinear_linear_depth"]["z"]))
    summary["analytic_on_the_lut_matches"] = depth_errors(np.array(results["analytic"]["z"])[have],
                                                          np.array(results["analytic"]["z_true"])[have])
    figure_4_1(out / "fig4_1.png", {BAND: table})
    doc = {"sensor": "psvs", "image_size_px": [config.width_px, config.height_px], "case": config.case,
           "baseline_mm": 1e3 * config.baseline_m, "calibration_depths_mm": list(depths_mm),
           "test_depths_mm": list(test_depths_mm), "table_circles": int(len(table.ij)),
           "depth_errors_between_planes": summary, "flagged": flags,
           "board": {"spacing_mm": 1e3 * board.spacing_m, "diameter_mm": 1e3 * board.diameter_m}}
    write_json_document(out / "lut.json", "psvs_sim.lut_report", 1, {"depth": "mm", "error": "mm and % of depth"}, doc)
    return doc
