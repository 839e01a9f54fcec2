"""Damped-least-squares IK: reaches random reachable poses, reports failure on unreachable
ones (with the residual, in bounded work), respects the joint limits."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rot_x, rotation_angle
from psvs_sim.robot import Kinematics, solve_ik


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


def test_reaches_200_random_reachable_poses(kin):
    rng = np.random.default_rng(11)
    for k in range(200):
        q_true = rng.uniform(kin.limits.lower, kin.limits.upper)
        target = kin.forward(q_true)
        result = solve_ik(kin, target, seed=k)
        assert result.success, (k, result.message)
        T = kin.forward(result.q)  # check the answer independently of the solver's own residual
        assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 1e-6
        assert rotation_angle(T[:3, :3].T @ target[:3, :3]) < 1e-6
        assert kin.limits.contains(result.q)


def test_other_frames(kin):
    q = np.radians([80, 50, -140, 10, -70, 30])
    for frame in ("tool", "psvs_mount", "dh_frame6"):
        result = solve_ik(kin, kin.forward(q, frame), frame=frame, q0=q + 0.2)
        assert result.success and result.position_error_m < 1e-6


def test_unreachable_pose_fails_with_its_residual(kin):
    target = make_pose(rot_x(np.pi), [0.0, 3.0, 0.0])  # 3 m away; the reach is 1.34 m
    result = solve_ik(kin, target, restarts=5, max_iterations=50)
    assert not result.success
    assert "no solution" in result.message
    assert result.position_error_m > 3.0 - 1.35
    assert result.iterations <= 6 * 50
    assert kin.limits.contains(result.q)


def test_unreachable_pose_inside_the_reach(kin):
    """The flange at the shoulder point: closer than the reach, but the shoulder offset
    d3 = 0.19 m keeps the wrist centre 0.19 m from joint 1's axis, the flange >= 0.112 m."""
    result = solve_ik(kin, np.eye(4), restarts=5)
    assert not result.success
    assert result.position_error_m > 0.19 - 0.078 - 1e-6


@pytest.mark.parametrize("bad", [np.eye(3), np.full((4, 4), np.nan), np.diag([1.0, 1.0, -1.0, 1.0]),
                                 [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]])
def test_bad_target_raises_a_clear_error(kin, bad):
    with pytest.raises(InvalidInputError, match="T_target"):
        solve_ik(kin, bad)


def test_bad_q0_and_frame(kin):
    with pytest.raises(InvalidInputError, match="q0"):
        solve_ik(kin, np.eye(4), q0=np.full(6, 10.0))
    with pytest.raises(InvalidInputError, match="6 values"):
        solve_ik(kin, np.eye(4), q0=[0, 0])
    with pytest.raises(InvalidInputError, match="unknown frame 'wrist'"):
        solve_ik(kin, np.eye(4), frame="wrist")


def test_a_path_is_solved_from_neighbour_to_neighbour(kin):
    """solve_ik_path along FK poses of a smooth joint motion: each solution checked by FK; a
    target out of reach mid-path is reported, and the chain goes on from its best configuration."""
    from psvs_sim.robot import solve_ik_path

    s = np.linspace(0.0, 1.0, 50)[:, None]
    q_true = np.radians([80, 50, -140, 10, -70, 30]) + 0.3 * s * np.array([1.0, -0.5, 0.4, 0.8, -0.6, 1.0])
    targets = kin.forward_many(q_true)
    assert np.array_equal(targets, [kin.forward(q) for q in q_true])
    targets[20] = make_pose(rot_x(np.pi), [0.0, 3.0, 0.0])  # 3 m away
    r = solve_ik_path(kin, targets, q0=q_true[0] + 0.01, position_tol=1e-9, orientation_tol=1e-9)
    assert r.q.shape == (50, 6) and r.success.tolist() == [i != 20 for i in range(50)]
    assert r.position_error_m[20] > 1.6
    for q, T in zip(r.q[r.success], targets[r.success]):
        F = kin.forward(q)  # the answer checked independently of the solver's residual
        assert np.linalg.norm(F[:3, 3] - T[:3, 3]) < 1e-9 and rotation_angle(F[:3, :3].T @ T[:3, :3]) < 1e-9
    assert np.max(np.abs(r.q[r.success] - q_true[r.success])) < 1e-6  # the same arm configuration
    assert r.iterations < 50 * 10


def test_a_bad_path_target_is_named(kin):
    from psvs_sim.robot import solve_ik_path

    targets = np.array([np.eye(4)] * 3)
    targets[2, 3, 0] = 1.0
    with pytest.raises(InvalidInputError, match=r"targets\[2\] must have last row"):
        solve_ik_path(kin, targets)
    with pytest.raises(InvalidInputError, match=r"targets must have shape \(N, 4, 4\)"):
        solve_ik_path(kin, np.eye(4))
