"""Chessboard rendering and detection, Zhang calibration of the rig and the PSVS against the simulation's truth."""

import numpy as np
import pytest

from psvs_sim.calibration.hand_eye import calibrate_hand_eye
from psvs_sim.calibration.targets import Chessboard, detect_chessboard
from psvs_sim.calibration.zhang import ViewSet, calibrate_camera, calibrate_stereo
from psvs_sim.errors import ConfigError, InvalidInputError
from psvs_sim.geometry import invert_pose, make_pose, rotation_angle, rpy_to_matrix, transform_points
from psvs_sim.calibration.bench import DEFAULT_BOARD, CalibrationBench, calibrate_psvs, relative_rotation_deg
from psvs_sim.experiments.stereo.calibrate import calibrate_rig
from psvs_sim.experiments.stereo.camera import add_stereo_rig
from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.sensor.effects import SensorEffects

# Default: a mocap flange, 120 views (about 6 s per sensor on a quiet machine). Slow: the
# PUMA 761 reaching the views by IK (a quarter are out of reach), ARM_VIEWS planned.
N_VIEWS = 120
ARM_VIEWS = 160
CASES = [(N_VIEWS, 0, None), pytest.param(ARM_VIEWS, 0, "puma761", marks=pytest.mark.slow),
         pytest.param(ARM_VIEWS, 1, "puma761", marks=pytest.mark.slow), pytest.param(N_VIEWS, 1, None, marks=pytest.mark.slow)]
EFFECTS = SensorEffects()  # calibration images with the camera's noise and blur
# Bounds, about 3x the worst of what the default case measures (rig / PSVS, seed 0, 120 views:
# focal 0.018 % / 0.026 %, principal point 0.58 / 0.58 px, baseline 0.015 / 0.025 mm, hand-eye
# 0.15 / 0.28 mm and 0.022 / 0.018 deg) and the arm-driven runs the README reports (focal
# 0.025 %, principal point 0.98 px, baseline 0.013 mm, hand-eye 0.17 mm and 0.036 deg).
FOCAL_REL = 2.5e-3  # the arm-driven rig run of seed 1 (slow): 0.092 %, the worst measured
PRINCIPAL_PX = 1.0  # 1.02x the arm runs' 0.98 px: already at the figure
BASELINE_M = 0.075e-3
HAND_EYE_M = 0.8e-3
HAND_EYE_DEG = 0.11


def test_detected_corners_are_where_opencv_projects_them():
    rig = StereoRigConfig.realistic()
    bench = CalibrationBench(lambda body: add_stereo_rig(body, rig), rig.width, rig.height, robot=None)
    try:
        T_left_board = make_pose(rpy_to_matrix(0.2, -0.3, 0.1), [-0.04, -0.03, 0.5])
        T_world_flange = bench.T_world_board @ invert_pose(T_left_board) @ invert_pose(rig.T_flange_left)
        left, _, _ = bench.render_pair(T_world_flange)
    finally:
        bench.close()
    uv = detect_chessboard(left, DEFAULT_BOARD)
    expected, _ = rig.project(transform_points(T_left_board, DEFAULT_BOARD.object_points().astype(float)))
    err = uv - expected
    assert np.abs(err).max() < 0.3 and np.sqrt((err**2).mean()) < 0.1
    assert detect_chessboard(np.zeros_like(left), DEFAULT_BOARD) is None


@pytest.mark.parametrize("n_views,seed,robot", CASES)
def test_rig_calibration_recovers_the_truth(n_views, seed, robot):
    truth = StereoRigConfig.realistic()
    cal, run = calibrate_rig(truth, n_views, seed=seed, progress=False, effects=EFFECTS, robot=robot)
    s = run.stereo
    assert s.n_views_left >= 60 and s.n_views_right >= 60 and s.n_views >= 40
    for K, K0 in ((cal.K_left, truth.K_left), (cal.K_right, truth.K_right)):
        assert np.all(np.abs(np.diag(K)[:2] / np.diag(K0)[:2] - 1) < FOCAL_REL)
        assert np.all(np.abs(K[:2, 2] - K0[:2, 2]) < PRINCIPAL_PX)
    assert abs(cal.baseline_m - truth.baseline_m) < BASELINE_M
    # The toe-in/tilt/roll of the right camera is found (0.3 deg), not assumed away.
    assert relative_rotation_deg(run) == pytest.approx(np.degrees(rotation_angle(truth.T_left_right[:3, :3])), abs=0.05)
    E = invert_pose(truth.T_flange_left) @ cal.T_flange_left
    assert np.linalg.norm(E[:3, 3]) < HAND_EYE_M and np.degrees(rotation_angle(E[:3, :3])) < HAND_EYE_DEG


@pytest.mark.parametrize("n_views,seed,robot", CASES)
def test_psvs_calibration_recovers_the_truth(n_views, seed, robot):
    from psvs_sim.optics.config import PSVSConfig

    truth = PSVSConfig()
    cal, run = calibrate_psvs(truth, n_views, seed=seed, progress=False, effects=EFFECTS, robot=robot)
    assert run.stereo.shared_intrinsics and run.stereo.n_views >= 40
    assert abs(cal.f_px / truth.f_px - 1) < FOCAL_REL
    assert np.all(np.abs(np.subtract(cal.principal_point, truth.principal_point)) < PRINCIPAL_PX)
    assert abs(cal.baseline_m - truth.baseline_m) < BASELINE_M
    # The virtual cameras are parallel by construction: 0.0036 deg measured (default case).
    assert relative_rotation_deg(run) < 0.015
    E = invert_pose(truth.T_flange_cam) @ cal.T_flange_cam
    assert np.linalg.norm(E[:3, 3]) < HAND_EYE_M and np.degrees(rotation_angle(E[:3, :3])) < HAND_EYE_DEG


def _synthetic_views(n, rng, board=DEFAULT_BOARD):
    K = np.array([[1600.0, 0, 320], [0, 1600, 240], [0, 0, 1]])
    uvs = []
    for _ in range(n):
        R = rpy_to_matrix(*rng.uniform(-0.5, 0.5, 3))
        T = make_pose(R, -R @ board.centre + [0, 0, 0.6])
        P = transform_points(T, board.object_points().astype(float))
        uvs.append((K @ (P / P[:, 2:]).T).T[:, :2])
    return K, uvs


def test_zhang_on_exact_corners_is_exact():
    K, uvs = _synthetic_views(6, np.random.default_rng(3))
    cal = calibrate_camera(uvs, DEFAULT_BOARD, (640, 480))
    assert np.allclose(cal.K, K, atol=1e-3) and cal.rms_px < 1e-4


def test_too_few_views_and_never_detected_are_clear_errors():
    _, uvs = _synthetic_views(3, np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match="too few calibration views: the board was found in 3 of 5, need at least 4"):
        calibrate_camera(uvs + [None, None], DEFAULT_BOARD, (640, 480))
    with pytest.raises(InvalidInputError, match="never detected"):
        calibrate_stereo(ViewSet(DEFAULT_BOARD, (640, 480), [None] * 5, [None] * 5, [np.eye(4)] * 5), shared_intrinsics=True)
    with pytest.raises(ConfigError, match="cols != rows"):
        Chessboard(cols=6, rows=6)


def test_hand_eye_on_exact_data_and_its_errors():
    rng = np.random.default_rng(5)
    X = make_pose(rpy_to_matrix(0.1, -0.2, 0.3), [0.02, -0.01, 0.1])  # T_flange_cam
    T_base_board = make_pose(rpy_to_matrix(1.5, 0, 0.2), [0.1, 0.8, 0.4])
    flanges = [make_pose(rpy_to_matrix(*rng.uniform(-0.4, 0.4, 3)), rng.uniform(-0.2, 0.2, 3)) for _ in range(8)]
    boards = [invert_pose(F @ X) @ T_base_board for F in flanges]
    he = calibrate_hand_eye(flanges, boards)
    assert np.allclose(he.T_flange_cam, X, atol=1e-8) and he.board_scatter_mm < 1e-6
    with pytest.raises(InvalidInputError, match="too few hand-eye poses: 3"):
        calibrate_hand_eye(flanges[:3], boards[:3])
    with pytest.raises(InvalidInputError, match="rotate the flange by only"):
        calibrate_hand_eye([make_pose(t=[0.1 * i, 0, 0]) for i in range(5)], boards[:5])
    with pytest.raises(InvalidInputError, match="method must be one of"):
        calibrate_hand_eye(flanges, boards, method="magic")
