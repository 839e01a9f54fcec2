import numpy as np
import pinocchio as pin

from psvs_sim.control import dls
from psvs_sim.control.dls import CameraTwistResolver, manipulability
from psvs_sim.geometry import invert_pose, make_pose, rot_x, rot_z, theta_u
from psvs_sim.jit import kernel_input


def dls_solve(J, x, w0=0.3, mu_max=0.1):
    """The damped least-squares kernel (the resolver's) on one task velocity."""
    return dls._dls(kernel_input(J), kernel_input(x), float(w0), float(mu_max))


def limit_avoidance(q, qd, lower, upper, zone):
    """The resolver's limit-zone kernel: velocities toward a near limit scaled by distance / zone."""
    return dls._limit_zone(kernel_input(q), kernel_input(qd), kernel_input(lower), kernel_input(upper), float(zone))


class SampleKinematics:
    """Pinocchio's sample 6-DOF manipulator with the contract of psvs_sim.robot.Kinematics."""

    def __init__(self):
        self.model = pin.buildSampleModelManipulator()
        self.data = self.model.createData()

    def frame_id(self, frame):
        return self.model.getFrameId("effector_body")

    def pose_and_jacobian_unchecked(self, q, fid):
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return self.data.oMf[fid].homogeneous.copy(), J.copy()

    def local_jacobian_unchecked(self, q, fid):
        return pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL).copy()


T_FLANGE_CAM = make_pose(rot_x(0.2) @ rot_z(0.4), [0.05, -0.03, 0.12])
Q0 = np.array([0.3, -0.6, 0.9, 0.4, 0.7, -0.2])


def resolver():
    kin = SampleKinematics()
    return CameraTwistResolver(kin, T_FLANGE_CAM, -3.14 * np.ones(6), 3.14 * np.ones(6))


def test_joint_velocities_move_the_camera_with_the_twist():
    res = resolver()
    twist = np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.2])
    qd = res.joint_velocities(Q0, twist)
    h = 1e-6
    T0, _ = res.camera_pose_and_jacobian(Q0)
    T1, _ = res.camera_pose_and_jacobian(pin.integrate(res.kin.model, Q0, qd * h))
    D = invert_pose(T0) @ T1  # displacement in the camera frame
    measured = np.concatenate([D[:3, 3], theta_u(D[:3, :3])]) / h
    np.testing.assert_allclose(measured, twist, atol=1e-5)


def test_camera_frame_solve_equals_the_world_aligned_one():
    """The resolver solves in camera axes (adjoint of the local flange Jacobian); the same
    damped solution from the world-aligned camera Jacobian with the twist in world axes."""
    res = resolver()
    twist = np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.2])
    damped = []
    for q in (Q0, np.array([1.0, -0.5, -1.2, 2.0, -1.0, 0.8])):
        T_wc, J = res.camera_pose_and_jacobian(q)
        R = T_wc[:3, :3]
        x = np.concatenate([R @ twist[:3], R @ twist[3:]])
        expect = limit_avoidance(q, dls_solve(J, x), res.lower, res.upper, res.zone)
        np.testing.assert_allclose(res.joint_velocities(q, twist), expect, rtol=1e-10, atol=1e-13)
        damped.append(manipulability(J) < res.w0)
    assert damped == [False, True]


def test_dls_is_exact_away_from_singularities_and_bounded_at_them():
    res = resolver()
    _, J = res.camera_pose_and_jacobian(Q0)
    assert manipulability(J) > 0.3  # above the damping threshold w0
    x = np.arange(1.0, 7.0) * 0.01
    np.testing.assert_allclose(dls_solve(J, x), np.linalg.solve(J, x), rtol=1e-12)
    Js = J.copy()
    Js[:, 5] = Js[:, 4]  # two identical columns: singular
    assert manipulability(Js) < 1e-6
    qd = dls_solve(Js, x)
    assert np.all(np.isfinite(qd)) and np.linalg.norm(qd) < 1e3 * np.linalg.norm(x)


def test_limit_avoidance_scales_only_motion_toward_the_limit():
    q = np.array([0.95, 0.95, -0.95, 0.0])
    qd = np.array([1.0, -1.0, -1.0, 1.0])
    out = limit_avoidance(q, qd, -np.ones(4), np.ones(4), zone=0.1)
    np.testing.assert_allclose(out, [0.5, -1.0, -0.5, 1.0])


def test_limit_avoidance_at_slow_speeds_and_beyond_the_limit():
    # slow motion toward the lower limit is scaled by the room to it (0.05 / 0.1), whatever its speed;
    # a joint already past a limit may not go further (room < 0: no motion, never a reversal)
    q = np.array([-0.95, -0.95, 1.02, -1.03])
    qd = np.array([-0.5, -0.01, 0.3, -2.0])
    out = limit_avoidance(q, qd, -np.ones(4), np.ones(4), zone=0.1)
    np.testing.assert_allclose(out, [-0.25, -0.005, 0.0, 0.0], atol=1e-15)


def test_the_resolver_slows_joints_within_its_default_zone_of_0_1_rad():
    r = resolver()
    q = Q0.copy()
    q[0] = 3.14 - 0.05  # 0.05 rad from the upper limit: half of any speed toward it
    full = CameraTwistResolver(SampleKinematics(), T_FLANGE_CAM, -10 * np.ones(6), 10 * np.ones(6))
    twist = np.array([0.02, -0.01, 0.03, 0.05, 0.02, -0.04])
    if full.joint_velocities(q, twist)[0] < 0:
        twist = -twist  # drive joint 1 toward its upper limit
    free, limited = full.joint_velocities(q, twist), r.joint_velocities(q, twist)
    assert free[0] > 0
    np.testing.assert_allclose(limited[0], 0.5 * free[0], rtol=1e-9)
    np.testing.assert_allclose(limited[1:], free[1:], rtol=1e-12)


def test_manipulability_of_a_singular_jacobian_is_zero_not_nan():
    # det(J J^T) of a rank-deficient J rounds to tiny values of either sign; the measure clamps at 0
    rng = np.random.default_rng(4)
    values = []
    for _ in range(200):
        J = rng.normal(size=(6, 6))
        J[5] = J[0] + J[1]  # rank 5
        values.append(manipulability(J))
    # the round-off of det(J J^T) here reaches 7e-11 (entries of order 1): sqrt below 1e-5
    assert all(0.0 <= v < 1e-5 for v in values)
    assert min(values) == 0.0  # some determinants came out negative: clamped, not sqrt of a negative


def test_damped_solution_is_the_closed_form_with_nakamuras_damping():
    """Near a singularity: qd = J^T (J J^T + mu^2 I)^-1 x with mu^2 = mu_max^2 (1 - w/w0)^2,
    computed here with LAPACK's general solver."""
    _, J = resolver().camera_pose_and_jacobian(np.array([1.0, -0.5, -1.2, 2.0, -1.0, 0.8]))
    x = np.array([0.01, -0.02, 0.03, 0.1, 0.0, -0.1])
    w = manipulability(J)
    assert 0 < w < 0.3
    mu2 = 0.1**2 * (1 - w / 0.3) ** 2
    expect = J.T @ np.linalg.solve(J @ J.T + mu2 * np.eye(6), x)
    np.testing.assert_allclose(dls_solve(J, x), expect, rtol=1e-10)
    # a wide task Jacobian (3 x 6): the minimum-norm solution away from singularities
    Jw = J[:3]
    np.testing.assert_allclose(dls_solve(Jw, x[:3], w0=1e-9), np.linalg.pinv(Jw) @ x[:3], rtol=1e-10)


def test_no_damping_at_a_singularity_gives_nan_not_motion():
    _, J = resolver().camera_pose_and_jacobian(Q0)
    Js = J.copy()
    Js[2] = 0.0  # the camera cannot move along its z axis: J J^T exactly singular
    assert np.isnan(dls_solve(Js, np.ones(6) * 0.01, mu_max=0.0)).all()
    assert np.isfinite(dls_solve(Js, np.ones(6) * 0.01)).all()  # the default damping copes
