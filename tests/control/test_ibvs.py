import numpy as np
import pinocchio as pin
import pytest

from psvs_sim.control.ibvs import (INTERACTIONS, IBVSGoal, ibvs_twist, interaction_matrix, normalised, view_depths,
                                   view_twist_matrix)
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, make_pose, rotation_from_theta_u, theta_u, transform_points
from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole
from psvs_sim.targets import LedTarget

LEDS = LedTarget().led_positions()
DESIRED = make_pose(t=[0.0, 0.0, 0.55])
CONFIGS = {1: PSVSConfig(case=1), 2: PSVSConfig(case=2)}


def camera_moved(T_cam_tob, xi):
    """T_cam'_tob after the camera moves by the body twist xi (v, w) for unit time (Pinocchio's exp6)."""
    return invert_pose(pin.exp6(np.asarray(xi, dtype=float)).homogeneous) @ T_cam_tob


def features(config, project, T_cam_tob):
    return normalised(config, project(config, transform_points(T_cam_tob, LEDS)).uv)


def random_poses(rng, n):
    for _ in range(n):
        t = [rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.45, 0.8)]
        yield make_pose(rotation_from_theta_u(rng.uniform(-0.15, 0.15, 3)), t)


def fd_jacobian(config, project, T, h=1e-6):
    """ds/dxi (12, 6) by central differences of the projection under small camera twists."""
    J = np.zeros((12, 6))
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        J[:, k] = (features(config, project, camera_moved(T, xi)) - features(config, project, camera_moved(T, -xi))).ravel() / (2 * h)
    return J


@pytest.mark.parametrize("case", [1, 2])
def test_interaction_matrix_is_the_derivative_of_the_pinhole_projection(case):
    # The virtual pinholes are the model L is derived for: agreement to the finite
    # difference's own error (measured 3e-11 of the largest entry, h = 1e-6).
    config = CONFIGS[case]
    for T in random_poses(np.random.default_rng(case), 10):
        p = transform_points(T, LEDS)
        L = interaction_matrix(config, features(config, project_pinhole, T), view_depths(config, p))
        J = fd_jacobian(config, project_pinhole, T)
        for rows in (slice(0, 6), slice(6, 12)):  # left view, right view
            assert np.abs(J[rows] - L[rows]).max() < 1e-9 * np.abs(L[rows]).max()


@pytest.mark.parametrize("case", [1, 2])
def test_interaction_matrix_against_the_exact_projection(case):
    # The left view is an exact pinhole (two mirrors: a translation); the right view's rays
    # cross the tilted plate, which no pinhole reproduces: measured 1.9e-3 of the largest
    # entry at 450-800 mm, so 6e-3 (3x) bounds it.
    config = CONFIGS[case]
    worst_right = 0.0
    for T in random_poses(np.random.default_rng(10 + case), 10):
        p = transform_points(T, LEDS)
        L = interaction_matrix(config, features(config, project_exact, T), view_depths(config, p))
        J = fd_jacobian(config, project_exact, T)
        assert np.abs(J[:6] - L[:6]).max() < 1e-9 * np.abs(L[:6]).max()
        worst_right = max(worst_right, np.abs(J[6:] - L[6:]).max() / np.abs(L[6:]).max())
    assert 1e-4 < worst_right < 6e-3


def test_view_twist_is_the_body_twist_of_the_translated_camera():
    # A frame translated by c on the moving camera: its body twist by finite differences
    # (Pinocchio's log6 of its displacement) is W_c (v, w) = (v + w x c, w).
    rng = np.random.default_rng(3)
    h = 1e-7
    for c in (CONFIGS[1].centres_m["left"], CONFIGS[1].centres_m["right"], rng.uniform(-0.1, 0.1, 3)):
        T_cam_view = make_pose(t=c)
        xi = rng.normal(size=6)
        T_view_h = pin.exp6(xi * h).homogeneous @ T_cam_view
        fd = pin.log6(pin.SE3(invert_pose(T_cam_view) @ T_view_h)).vector / h
        np.testing.assert_allclose(fd, view_twist_matrix(c) @ xi, atol=1e-6)
        np.testing.assert_allclose(view_twist_matrix(c) @ xi, np.concatenate([xi[:3] + np.cross(xi[3:], c), xi[3:]]))


@pytest.mark.parametrize("interaction", INTERACTIONS)
@pytest.mark.parametrize("case", [1, 2])
def test_hand_derived_lateral_translation(case, interaction):
    # Camera displaced by d = (dx, dy, 0) from the goal, TOB plane parallel to the image:
    # every LED keeps its depth in each view and moves by exactly -d / Z, which is L's
    # v_x, v_y columns times d (whether L is current, desired or their mean). So
    # L^+ (s - s*) = (dx, dy, 0, 0, 0, 0) and the twist is -lambda (dx, dy, 0, 0, 0, 0).
    config = CONFIGS[case]
    goal = IBVSGoal.at_pose(config, LEDS, DESIRED)
    d = np.array([0.012, -0.007, 0.0])
    T = make_pose(t=DESIRED[:3, 3] - d)
    uv = project_pinhole(config, transform_points(T, LEDS)).uv
    v = ibvs_twist(config, uv, goal, gain=0.8, interaction=interaction)
    np.testing.assert_allclose(v, -0.8 * np.concatenate([d, np.zeros(3)]), atol=1e-12)


def test_twist_is_zero_at_the_goal_and_the_depth_comes_from_the_reconstruction():
    config = CONFIGS[1]
    goal = IBVSGoal.at_pose(config, LEDS, DESIRED)
    uv = project_pinhole(config, transform_points(DESIRED, LEDS)).uv
    np.testing.assert_allclose(ibvs_twist(config, uv, goal), 0.0, atol=1e-12)
    # the goal's depths in each view: 550 mm from the real camera plus b/2 (case 1's right view: - l)
    np.testing.assert_allclose(goal.Z[0], 0.55 + config.baseline_m / 2, atol=1e-12)
    np.testing.assert_allclose(goal.Z[1], 0.55 - config.centres_m["right"][2], atol=1e-12)


def closed_loop(config, offset_t, offset_theta_u, interaction, project=project_pinhole, steps=800, dt=0.028):
    """Pure kinematics: integrate the camera pose under the IBVS twist (no dynamics)."""
    goal = IBVSGoal.at_pose(config, LEDS, DESIRED)
    T = invert_pose(make_pose(rotation_from_theta_u(offset_theta_u), offset_t)) @ DESIRED
    errors = []
    for _ in range(steps):
        uv = project(config, transform_points(T, LEDS)).uv
        T = camera_moved(T, ibvs_twist(config, uv, goal, gain=1.0, interaction=interaction) * dt)
        E = T @ invert_pose(DESIRED)
        errors.append((np.linalg.norm(E[:3, 3]), np.linalg.norm(theta_u(E[:3, :3]))))
    return np.array(errors)


OFFSETS = [
    ([0.08, 0.08, 0.12], [0.14, -0.14, 0.14]),  # the corner of Servo-v1's start box (8 deg per axis)
    ([-0.08, 0.05, -0.12], [0.0, 0.0, 0.5]),
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.5]),  # 86 deg about the optical axis
    ([0.05, 0.0, 0.3], [0.0, 0.1, 0.0]),
]


@pytest.mark.parametrize("interaction", INTERACTIONS)
def test_closed_loop_converges_on_the_kinematic_model(interaction):
    # Near the goal L^+ L = I, so the error shrinks by (1 - lambda dt) per step (lambda = 1,
    # dt = 28 ms): measured within 0.3 % over steps 300-400, so 1 %. After 800 steps the
    # offsets of about 0.15 m and up to 86 deg end at most 2.0e-9 m and 2.0e-9 rad away
    # (measured), so 6e-9.
    for offset_t, offset_r in OFFSETS:
        err = closed_loop(CONFIGS[2], offset_t, offset_r, interaction)
        assert err[-1, 0] < 6e-9 and err[-1, 1] < 6e-9, (offset_t, offset_r, err[-1])
        total = err.sum(axis=1)
        assert total[399] / total[299] == pytest.approx((1 - 0.028) ** 100, rel=0.01)


def test_bad_input_is_named():
    config = CONFIGS[2]
    goal = IBVSGoal.at_pose(config, LEDS, DESIRED)
    uv = project_pinhole(config, transform_points(DESIRED, LEDS)).uv
    with pytest.raises(InvalidInputError, match="interaction"):
        ibvs_twist(config, uv, goal, interaction="average")
    with pytest.raises(InvalidInputError, match="uv"):
        ibvs_twist(config, uv[:, :2], goal)
    with pytest.raises(InvalidInputError, match="disparity"):
        ibvs_twist(config, uv[::-1], goal)  # views swapped: negative disparities
    with pytest.raises(InvalidInputError, match="outside a view"):
        IBVSGoal.at_pose(config, LEDS, make_pose(t=[0.5, 0.0, 0.55]))


def test_each_interaction_choice_is_the_law_of_the_module_docstring():
    """Off the goal (rotated and displaced, so that L and L* differ), v = -lambda L^+ (s - s*) with
    L the current interaction matrix, the desired one L*, or their mean, written out from the
    public interaction_matrix; lambda 0.5 by default. The goal is frozen."""
    import dataclasses

    config = CONFIGS[1]
    goal = IBVSGoal.at_pose(config, LEDS, DESIRED)
    T = make_pose(rotation_from_theta_u([0.05, -0.08, 0.1]), DESIRED[:3, 3] + [0.02, -0.01, 0.06])
    p = transform_points(T, LEDS)
    uv = project_pinhole(config, p).uv
    xy = normalised(config, uv)
    e = (xy - goal.xy).ravel()
    L = interaction_matrix(config, xy, view_depths(config, p))
    assert np.abs(L - goal.L).max() > 0.05  # the choices differ here
    # the names also as strings built at run time (equal, not the same objects as the literals)
    built = {name: "".join(list(name)) for name in ("current", "desired", "mean")}
    for interaction, M in (("current", L), ("desired", goal.L), ("mean", 0.5 * (L + goal.L)),
                           (built["desired"], goal.L), (built["mean"], 0.5 * (L + goal.L))):
        np.testing.assert_allclose(ibvs_twist(config, uv, goal, gain=0.7, interaction=interaction),
                                   -0.7 * np.linalg.pinv(M) @ e, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(ibvs_twist(config, uv, goal), ibvs_twist(config, uv, goal, gain=0.5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        goal.L = L
