"""The two-camera rig calibrated from its own rendered images, on the calibration bench of
:mod:`psvs_sim.calibration.bench`, and its calibration file.

``psvs_sim.rig_calibration`` v1 (``psvs_sim.fileio``: atomic, schema name + version +
units, validated): a calibrated :class:`StereoRigConfig` (``rig``, lengths in mm, K in
px; its rig frame is the left camera frame) and the ``report``
(:func:`psvs_sim.calibration.bench.calibration_report`); :func:`load_rig_calibration`
returns a config the reconstruction code uses exactly like the true one.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.calibration.bench import DEFAULT_BOARD, DEFAULT_ROBOT, CalibrationBench, CalibrationRun, board_aims
from psvs_sim.calibration.files import REPORT_UNITS
from psvs_sim.calibration.targets import Chessboard
from psvs_sim.experiments.stereo.camera import add_stereo_rig
from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.geometry import make_pose

RIG_SCHEMA = "psvs_sim.rig_calibration"
RIG_VERSION = 1
RIG_UNITS = {"K_*_px": "px", "T_*_R_t_mm": "row-major 3x3 rotation then translation in mm", **REPORT_UNITS}


def calibrate_rig(truth: StereoRigConfig, n_views: int = 90, seed: int = 0, board: Chessboard = DEFAULT_BOARD,
                  progress: bool = True, effects=None, robot: str | None = DEFAULT_ROBOT) -> tuple[StereoRigConfig, CalibrationRun]:
    """Calibrate the simulated rig ``truth`` from its images (with sensor ``effects``, or
    clean). The calibrated config's rig frame is its left camera frame (what a
    calibration can know)."""
    bench = CalibrationBench(lambda body: add_stereo_rig(body, truth), truth.width, truth.height, board, robot, effects=effects, seed=seed)
    try:
        # Aim each camera in turn at the board, then the rig's centre (nominal mounting only).
        aims = board_aims(truth.T_flange_rig @ make_pose(t=truth.T_rig_left[:3, 3]), truth.T_flange_rig @ make_pose(t=truth.T_rig_right[:3, 3]),
                     truth.T_flange_rig)
        run = bench.run(n_views, aims, False, np.random.default_rng(seed), progress=progress)
    finally:
        bench.close()
    s = run.stereo
    calibrated = StereoRigConfig(s.K_left, s.K_right, np.eye(4), s.T_left_right, truth.width, truth.height, run.hand_eye.T_flange_cam)
    return calibrated, run


def save_rig_calibration(path, config: StereoRigConfig, report: dict):
    return write_json_document(path, RIG_SCHEMA, RIG_VERSION, RIG_UNITS, {"rig": config.to_dict(), "report": report})


def load_rig_calibration(path) -> StereoRigConfig:
    doc = read_json_document(path, RIG_SCHEMA, (RIG_VERSION,))
    return StereoRigConfig.from_dict(require(doc, "rig", str(path)), f"{path}: rig")
