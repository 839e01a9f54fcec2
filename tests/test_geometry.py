"""Shared geometry against independent implementations (SciPy, MuJoCo)."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim import geometry as g
from psvs_sim.errors import InvalidInputError

rng = np.random.default_rng(7)
RANDOM_ROTATIONS = Rotation.random(200, random_state=3).as_matrix()


def test_rpy_is_scipy_extrinsic_xyz():
    for angles in rng.uniform(-np.pi, np.pi, (100, 3)) * [1, 0.49, 1]:
        assert np.allclose(g.rpy_to_matrix(*angles), Rotation.from_euler("xyz", angles).as_matrix(), atol=1e-12)
        assert np.allclose(g.matrix_to_rpy(g.rpy_to_matrix(*angles)), angles, atol=1e-9)


def test_rpy_gimbal_lock_still_reproduces_the_rotation():
    for thy in (np.pi / 2, -np.pi / 2):
        R = g.rpy_to_matrix(0.3, thy, -0.2)
        assert np.allclose(g.rpy_to_matrix(*g.matrix_to_rpy(R)), R, atol=1e-9)


def test_paper_state_vector_round_trip():
    state = np.array([25.125, 1050.125, 299.875, 160.005, 0.003, 9.992])
    T = g.state_to_pose(state)
    assert np.allclose(T[:3, 3], [0.025125, 1.050125, 0.299875])
    assert np.allclose(g.pose_to_state(T), state, atol=1e-9)


def test_state_vector_rejects_bad_input():
    with pytest.raises(InvalidInputError, match="shape"):
        g.state_to_pose([1, 2, 3])
    with pytest.raises(InvalidInputError, match="non-finite"):
        g.state_to_pose([0, 0, np.nan, 0, 0, 0])


@pytest.mark.parametrize("R", RANDOM_ROTATIONS[:100])
def test_theta_u_is_scipy_rotvec(R):
    assert np.allclose(g.theta_u(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-9)
    assert np.allclose(g.rotation_from_theta_u(g.theta_u(R)), R, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, np.pi - 1e-3, np.pi - 1e-6, np.pi])
def test_theta_u_near_zero_and_pi(angle):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    R = g.rotation_from_theta_u(angle * axis)
    assert np.allclose(g.rotation_from_theta_u(g.theta_u(R)), R, atol=1e-9)
    assert g.rotation_angle(R) == pytest.approx(angle, abs=1e-8)


def test_quaternion_matches_mujoco():
    for R in RANDOM_ROTATIONS:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        q = q if q[0] >= 0 else -q
        assert np.allclose(g.matrix_to_quat_wxyz(R), q, atol=1e-12)
        assert np.allclose(g.quat_wxyz_to_matrix(q), R, atol=1e-12)


def test_invert_and_transform():
    T = g.make_pose(RANDOM_ROTATIONS[0], [0.1, -0.2, 0.3])
    assert np.allclose(g.invert_pose(T) @ T, np.eye(4), atol=1e-12)
    p = rng.normal(size=(5, 3))
    assert np.allclose(g.transform_points(T, p), (T @ np.c_[p, np.ones(5)].T).T[:, :3])


def test_mujoco_camera_convention_is_a_half_turn_about_x():
    assert np.allclose(g.R_MJCAM_CVCAM, g.rot_x(np.pi), atol=1e-12)


def test_pose_error_is_the_distance_and_the_relative_rotation_angle():
    from psvs_sim.geometry import make_pose, pose_error, pose_errors, rotation_from_theta_u

    T_a = make_pose(rotation_from_theta_u([0.2, -0.1, 0.4]), [0.5, -0.2, 1.0])
    # 50 mm away, turned by 0.3 rad about an axis of its own frame
    T_b = make_pose(T_a[:3, :3] @ rotation_from_theta_u(0.3 * np.array([0.0, 0.6, 0.8])), T_a[:3, 3] + [0.03, 0.04, 0.0])
    pos, rot = pose_error(T_a, T_b)
    assert np.isclose(pos, 0.05, rtol=0, atol=1e-15) and np.isclose(rot, 0.3, rtol=0, atol=1e-12)
    assert pose_error(T_b, T_a) == pytest.approx((pos, rot), abs=1e-15)
    P, R = pose_errors(np.array([T_a, T_b]), np.array([T_b, T_b]))
    assert np.array_equal(P, [pos, 0.0]) and R[0] == rot and abs(R[1]) < 1e-7


def test_states_to_poses_is_state_to_pose_row_by_row():
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(-1500, 1500, (200, 3)), rng.uniform(-180, 180, (200, 3))])
    ref = np.array([g.make_pose(g.rpy_to_matrix(*np.radians(s[3:])), s[:3] / 1000.0) for s in states])
    assert np.allclose(g.states_to_poses(states), ref, rtol=0, atol=3e-16)  # measured 1 ulp: 1.1e-16
    assert np.array_equal(g.state_to_pose(states[7]), g.states_to_poses(states)[7])
    with pytest.raises(InvalidInputError, match=r"N x 6"):
        g.states_to_poses(states[:, :5])
