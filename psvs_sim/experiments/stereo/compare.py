"""``psvs-sim compare``: calibrate the PSVS and the two rigs from their own images, save and
reload the calibration files, reproduce Fig. 18, seed 002's focal-length fit (Figs. 6-7) and
the shutter-offset experiment, and write every result to one folder.

Files written to ``out``:

* ``calibration/psvs.json``, ``calibration/rig_ideal.json``, ``calibration/rig_realistic.json``
  -- the calibration files (:mod:`psvs_sim.calibration.files`,
  :mod:`psvs_sim.experiments.stereo.calibrate`), and ``calibration/psvs_config.json``, the calibrated PSVS as a plain ``PSVSConfig`` file (``PSVSConfig.load``);
* ``calibration.json`` -- each calibration against the simulation's truth, views used;
* ``compare.csv``, ``compare.json``, ``fig18.png`` -- Fig. 18 (``compare.json`` also holds
  the per-system summary and the ratios of the rigs' errors to the PSVS's);
* ``focal_fit.json``, ``fig6.png``, ``fig7.png`` -- seed 002's focal-length fit;
* ``unsync.json``, ``unsync.png`` -- depth errors of an unsynchronised rig swept by the arm.

``psvs="realistic"``: the PSVS is built with ``PSVSConfig.realistic()`` tolerances and
calibrated as built (:func:`psvs_sim.calibration.built_psvs.calibrate_built_psvs`: per-view
intrinsics and distortion, the relative pose; ``calibration/psvs.json`` then holds the
model its calibration chose, ``calibration.json`` each tolerance's recovery), against the
realistic rig calibrated from its images: the honest Fig. 18. Fig. 18 also gets
``psvs_nominal``, the built PSVS measured with its drawing (the paper's equations).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from psvs_sim.calibration import files
from psvs_sim.calibration.bench import DEFAULT_ROBOT, calibrate_psvs, calibration_report
from psvs_sim.calibration.built_psvs import calibrate_built_psvs, recovery
from psvs_sim.experiments.stereo import fig18
from psvs_sim.experiments.stereo.calibrate import calibrate_rig, load_rig_calibration, save_rig_calibration
from psvs_sim.experiments.stereo.focal_fit import plot_fig6_fig7, seed002_fits
from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.experiments.stereo.unsync import plot_unsync, shutter_offset_experiment
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
from psvs_sim.geometry import invert_pose, rotation_angle
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.perception.two_view import model_name
from psvs_sim.progress import note
from psvs_sim.sensor.effects import SensorEffects

SCHEMA = "psvs_sim.compare"
VERSION = 1
SYSTEMS = ("psvs", "rig_ideal", "rig_realistic", "rig_realistic_uncalibrated")


def _he_error(T_true, T_cal) -> dict:
    E = invert_pose(T_true) @ T_cal
    return {"hand_eye_translation_error_mm": float(np.linalg.norm(E[:3, 3]) * 1e3),
            "hand_eye_rotation_error_deg": float(np.degrees(rotation_angle(E[:3, :3])))}


def psvs_calibration_errors(truth, cal) -> dict:
    return {
        "focal_error_pct": 100 * (cal.f_px / truth.f_px - 1),
        "principal_point_error_px": np.subtract(cal.principal_point, truth.principal_point).tolist(),
        "baseline_error_mm": (cal.baseline_m - truth.baseline_m) * 1e3,
        **_he_error(truth.T_flange_cam, cal.T_flange_cam),
    }


def rig_calibration_errors(truth: StereoRigConfig, cal: StereoRigConfig) -> dict:
    R_err = cal.T_left_right[:3, :3].T @ truth.T_left_right[:3, :3]
    return {
        "focal_left_error_pct": (100 * (np.diag(cal.K_left)[:2] / np.diag(truth.K_left)[:2] - 1)).tolist(),
        "focal_right_error_pct": (100 * (np.diag(cal.K_right)[:2] / np.diag(truth.K_right)[:2] - 1)).tolist(),
        "principal_point_left_error_px": (cal.K_left[:2, 2] - truth.K_left[:2, 2]).tolist(),
        "principal_point_right_error_px": (cal.K_right[:2, 2] - truth.K_right[:2, 2]).tolist(),
        "baseline_error_mm": (cal.baseline_m - truth.baseline_m) * 1e3,
        "relative_rotation_error_deg": float(np.degrees(rotation_angle(R_err))),
        **_he_error(truth.T_flange_left, cal.T_flange_left),
    }


def _calibrate_psvs(out: Path, psvs, n_views: int, seed: int, effects, progress: bool):
    """Calibrate the PSVS from its own images, save the file and read back what it says:
    (the model perception uses, the calibration's facts)."""
    path = out / "calibration" / "psvs.json"
    if psvs.is_ideal:
        cal_psvs, run_psvs = calibrate_psvs(psvs, n_views, seed, progress=progress, effects=effects)
        files.save_psvs_calibration(path, cal_psvs, calibration_report(run_psvs))
        cal_psvs = files.load_psvs_calibration(path, expect=psvs)
        cal_psvs.save(out / "calibration" / "psvs_config.json")  # for anything that reads a PSVSConfig file
        return cal_psvs, {**calibration_report(run_psvs), **psvs_calibration_errors(psvs, cal_psvs)}
    cal = calibrate_built_psvs(psvs, n_views, seed, robot=DEFAULT_ROBOT, effects=effects, progress=progress)
    report = {**cal.report(), "recovery": recovery(psvs, cal)}
    files.save_psvs_calibration(path, cal.model, report, paper=cal.paper)
    model = files.load_psvs_calibration(path, expect=psvs)
    if isinstance(model, PSVSConfig):
        model.save(out / "calibration" / "psvs_config.json")
    return model, report


def run(out, n_views: int = 200, seed: int = 0, distances_m=fig18.DISTANCES_M, progress: bool = True, psvs: str = "drawing") -> dict:
    """Everything of the module docstring; returns the ``compare.json`` payload."""
    out = Path(out)
    effects = SensorEffects()  # the same camera noise and blur for every sensor
    kind, psvs = psvs, (PSVSConfig() if psvs == "drawing" else PSVSConfig.realistic())  # b = 100 mm, the paper's camera
    rigs = {"rig_ideal": StereoRigConfig.ideal(psvs.baseline_m, K=psvs.K, width=psvs.width_px, height=psvs.height_px),
            "rig_realistic": StereoRigConfig.realistic(psvs.baseline_m, K=psvs.K, width=psvs.width_px, height=psvs.height_px)}

    # 1. Calibrate each sensor from its own images; save, then use what the files say.
    note("compare", f"calibrating the PSVS ({kind}) from {n_views} views", enabled=progress)
    cal_psvs, calib_psvs = _calibrate_psvs(out, psvs, n_views, seed, effects, progress)
    calib = {"psvs": calib_psvs}
    cal_rigs = {}
    for name, truth in rigs.items():
        note("compare", f"calibrating {name} from {n_views} views", enabled=progress)
        cal, run_rig = calibrate_rig(truth, n_views, seed, progress=progress, effects=effects)
        save_rig_calibration(out / "calibration" / f"{name}.json", cal, calibration_report(run_rig))
        cal_rigs[name] = load_rig_calibration(out / "calibration" / f"{name}.json")
        calib[name] = {**calibration_report(run_rig), **rig_calibration_errors(truth, cal_rigs[name])}
    write_json_document(out / "calibration.json", "psvs_sim.calibration_check", 1,
                        {"*_pct": "%", "*_px": "px", "*_mm": "mm", "*_deg": "deg"}, {"systems": calib})

    # 2. Fig. 18.
    rows = fig18.error_rows("psvs", fig18.sweep_psvs(psvs, cal_psvs, distances_m, effects, seed, progress))
    for name, truth in rigs.items():
        rows += fig18.error_rows(name, fig18.sweep_rig(truth, cal_rigs[name], distances_m, effects, seed, progress, name))
    # The realistic rig used as if it were ideal (eq. 1 with its nominal f, b, parallel axes):
    # what its imperfections cost when calibration and rectification do not model them.
    rows += fig18.error_rows(SYSTEMS[3], fig18.sweep_rig(rigs["rig_realistic"], rigs["rig_ideal"], distances_m, effects, seed,
                                                         progress, SYSTEMS[3]))
    systems = SYSTEMS
    if not psvs.is_ideal:  # the built PSVS used as if it were the drawing: what its tolerances cost
        systems = SYSTEMS + ("psvs_nominal",)
        rows += fig18.error_rows("psvs_nominal", fig18.sweep_psvs(psvs, psvs.nominal(), distances_m, effects, seed, progress))
    summary = fig18.summary(rows)
    ratios = {f"{name}_over_psvs_{q}_error": summary[name][f"{q}_mean_abs_error_pct"] / summary["psvs"][f"{q}_mean_abs_error_pct"]
              for name in systems[1:] for q in fig18.QUANTITIES}
    header = [k for k in rows[0] if k != "note"] + ["note"]
    atomic_write_csv(out / "compare.csv", header, [[r[k] if r[k] is not None else "" for k in header] for r in rows])
    atomic_write_figure(out / "fig18.png", fig18.plot_fig18(
        rows, f"Fig. 18: errors vs distance, b = {psvs.baseline_m * 1e3:.0f} mm, each system calibrated from its own images"
              + ("" if psvs.is_ideal else " (PSVS as built)")))

    # 3. Seed 002: focal-length fit and the unsynchronised rig.
    fits = seed002_fits(progress=progress)
    fig6, fig7 = plot_fig6_fig7(fits)
    atomic_write_figure(out / "fig6.png", fig6)
    atomic_write_figure(out / "fig7.png", fig7)
    write_json_document(out / "focal_fit.json", "psvs_sim.focal_fit", 1, {"*_px": "px", "*_mm": "mm", "*_pct": "%"},
                        {"lenses": [f.to_dict() for f in fits]})
    unsync = shutter_offset_experiment(rigs["rig_ideal"], progress=progress)
    atomic_write_figure(out / "unsync.png", plot_unsync(unsync))
    write_json_document(out / "unsync.json", "psvs_sim.unsync", 1, {"speed_mps": "m/s", "*_ms": "ms", "*_mm": "mm"},
                        {"rows": unsync})

    payload = {"psvs": kind, "psvs_model": model_name(cal_psvs), "systems": list(systems), "distances_mm": [float(d * 1e3) for d in distances_m], "n_calibration_views": n_views,
               "summary": summary, "ratios": ratios, "calibration": calib, "rows": rows,
               "focal_fit": [{k: v for k, v in f.to_dict().items() if k in ("lens", "focal_true_px", "focal_fit_px", "focal_error_pct")}
                             for f in fits]}
    write_json_document(out / "compare.json", SCHEMA, VERSION,
                        {"*_mm": "mm", "*_pct": "% of the true value", "*_px": "px", "*_deg": "deg"}, payload)
    return payload

