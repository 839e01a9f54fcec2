import numpy as np
import pytest

from psvs_sim.control.pbvs import AdaptiveGain, interaction_matrix, pbvs_error, pbvs_twist
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, make_pose, rot_z, rotation_from_theta_u, theta_u


def twist_exp(xi, dt):
    """Displacement of a frame moving with the constant body twist xi for dt (SE(3) exp)."""
    v, w = np.asarray(xi[:3]) * dt, np.asarray(xi[3:]) * dt
    th = np.linalg.norm(w)
    R = rotation_from_theta_u(w)
    if th < 1e-12:
        V = np.eye(3)
    else:
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / th
        V = np.eye(3) + (1 - np.cos(th)) / th * K + (th - np.sin(th)) / th * K @ K
    return make_pose(R, V @ v)


def random_pose(rng, angle=1.0, dist=0.3):
    return make_pose(rotation_from_theta_u(rng.uniform(-1, 1, 3) * angle / np.sqrt(3)), rng.uniform(-dist, dist, 3))


DESIRED = make_pose(t=[0.0, 0.0, 0.55])


def test_hand_derived_pure_translation():
    # TOB 50 mm too far along the optical axis: the camera must advance along +Z at lambda*50 mm/s.
    v = pbvs_twist(make_pose(t=[0.0, 0.0, 0.60]), DESIRED, gain=2.0)
    np.testing.assert_allclose(v, [0, 0, 0.1, 0, 0, 0], atol=1e-12)


def test_hand_derived_pure_rotation_about_axis():
    # TOB seen rotated by +a about the optical axis: the camera turns by +a about its Z axis.
    a = 0.3
    v = pbvs_twist(make_pose(rot_z(a), [0.0, 0.0, 0.55]), DESIRED, gain=1.5)
    np.testing.assert_allclose(v, [0, 0, 0, 0, 0, 1.5 * a], atol=1e-12)


def test_twist_equals_minus_lambda_pinv_L_e():
    rng = np.random.default_rng(1)
    for _ in range(20):
        T = DESIRED @ random_pose(rng, angle=2.5)
        e, T_cd_c = pbvs_error(T, DESIRED)
        expect = -0.7 * np.linalg.pinv(interaction_matrix(T_cd_c)) @ e
        np.testing.assert_allclose(pbvs_twist(T, DESIRED, 0.7), expect, atol=1e-12)


def test_interaction_matrix_against_finite_differences():
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(20):
        T_cd_c = random_pose(rng, angle=2.8)
        L = interaction_matrix(T_cd_c)
        s0 = np.concatenate([T_cd_c[:3, 3], theta_u(T_cd_c[:3, :3])])
        J = np.zeros((6, 6))
        for k in range(6):
            xi = np.zeros(6)
            xi[k] = 1.0
            Tp = T_cd_c @ twist_exp(xi, h)  # the current camera moves with xi in its own frame
            Tm = T_cd_c @ twist_exp(xi, -h)
            sp = np.concatenate([Tp[:3, 3], theta_u(Tp[:3, :3])])
            sm = np.concatenate([Tm[:3, 3], theta_u(Tm[:3, :3])])
            J[:, k] = (sp - sm) / (2 * h)
        np.testing.assert_allclose(L, J, atol=1e-6)
        assert np.allclose(s0, pbvs_error(invert_pose(T_cd_c) @ DESIRED, DESIRED)[0], atol=1e-12)


def test_closed_loop_converges_exponentially():
    # Constant gain: de/dt = L v = -lambda e, so e(t) = e(0) exp(-lambda t) exactly.
    rng = np.random.default_rng(3)
    lam, dt = 1.3, 1e-3
    T = DESIRED @ random_pose(rng, angle=1.5, dist=0.2)
    e0, _ = pbvs_error(T, DESIRED)
    for _ in range(1000):
        # midpoint rule on SE(3)
        v1 = pbvs_twist(T, DESIRED, lam)
        Tmid = invert_pose(twist_exp(v1, dt / 2)) @ T
        v2 = pbvs_twist(Tmid, DESIRED, lam)
        T = invert_pose(twist_exp(v2, dt)) @ T
    e1, _ = pbvs_error(T, DESIRED)
    np.testing.assert_allclose(e1, e0 * np.exp(-lam * 1.0), atol=1e-6)


def test_adaptive_gain():
    g = AdaptiveGain()
    assert g(0.0) == pytest.approx(4.0)
    assert g(1e6) == pytest.approx(0.4)
    h = 1e-7
    assert (g(h) - g(0.0)) / h == pytest.approx(-30.0, rel=1e-5)
    # the twist uses lambda(|e|_inf)
    T = make_pose(t=[0.0, 0.0, 0.60])
    np.testing.assert_allclose(pbvs_twist(T, DESIRED, g)[2], 0.05 * g(0.05), rtol=1e-12)


def test_bad_inputs():
    with pytest.raises(InvalidInputError, match="T_cam_tob"):
        pbvs_twist(np.eye(3), DESIRED)
    bad = np.eye(4)
    bad[0, 0] = np.nan
    with pytest.raises(InvalidInputError, match="T_cam_tob_desired"):
        pbvs_twist(DESIRED, bad)
    with pytest.raises(InvalidInputError, match="gain"):
        pbvs_twist(DESIRED, DESIRED, gain=-1.0)
    with pytest.raises(InvalidInputError, match="l0"):
        AdaptiveGain(l0=0.1, linf=0.4)


def test_interaction_matrix_at_and_just_above_zero_rotation():
    from psvs_sim.geometry import skew

    # At theta = 0 the series is the identity. Just above the 1e-8 switch, theta / 2 takes
    # _sinc's Taylor branch; there k -> 1/12 and k [tu]x^2 is about 1e-17, so L is
    # blockdiag(R, I + [tu]x / 2) to rounding.
    assert np.array_equal(interaction_matrix(make_pose(t=[0.01, -0.02, 0.5])), np.block(
        [[np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), np.eye(3)]]))
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    for theta in (1.5e-8, 5e-8):
        R = rotation_from_theta_u(theta * axis)
        L = interaction_matrix(make_pose(R, [0.01, -0.02, 0.5]))
        expected = np.zeros((6, 6))
        expected[:3, :3] = R
        expected[3:, 3:] = np.eye(3) + 0.5 * skew(theta * axis)
        np.testing.assert_allclose(L, expected, rtol=0, atol=1e-15)


def test_gain_checks_on_the_fast_path():
    T = make_pose(t=[0.01, 0.0, 0.6])
    # The default gain is 0.5 (ViSP's vpServo default in the paper's runs).
    np.testing.assert_array_equal(pbvs_twist(T, DESIRED), pbvs_twist(T, DESIRED, gain=0.5))
    # c*t_c = t* - t = (-0.01, 0, -0.05): the camera moves right and towards the TOB.
    np.testing.assert_allclose(pbvs_twist(T, DESIRED, gain=0.5)[:3], [0.005, 0.0, 0.025], rtol=1e-12)
    for bad in (0.0, -0.5, np.inf, float("inf"), float("nan")):
        with pytest.raises(InvalidInputError, match="gain"):
            pbvs_twist(T, DESIRED, gain=bad)


def test_adaptive_gain_parameters():
    import dataclasses

    # slope0 = 0 is allowed: a constant gain l0.
    assert AdaptiveGain(2.0, 0.5, 0.0)(10.0) == 2.0
    with pytest.raises(InvalidInputError, match="l0"):
        AdaptiveGain(l0=0.4, linf=0.4)  # l0 must exceed linf, not equal it
    with pytest.raises(dataclasses.FrozenInstanceError):
        AdaptiveGain().l0 = 1.0


def test_twist_from_error_alone_is_the_pose_twist():
    from psvs_sim.control.pbvs import twist_from_error

    rng = np.random.default_rng(5)
    for _ in range(20):
        T = random_pose(rng) @ DESIRED
        e, _ = pbvs_error(T, DESIRED)
        np.testing.assert_allclose(twist_from_error(e, 0.7), pbvs_twist(T, DESIRED, 0.7), rtol=1e-10, atol=1e-14)


def test_saturate_twist_scales_the_whole_twist():
    from psvs_sim.control.pbvs import saturate_twist

    limits = np.array([0.05, 0.05, 0.05, 0.1, 0.1, 0.1])
    xi = np.array([0.2, -0.01, 0.0, 0.05, 0.0, -0.3])  # 4x and 3x over: scaled by 1/4
    np.testing.assert_allclose(saturate_twist(xi, limits), xi / 4.0, rtol=1e-15)
    np.testing.assert_allclose(saturate_twist(xi / 3.0, limits), xi / 4.0, rtol=1e-15)  # 1.33x over
    inside = np.array([0.05, -0.01, 0.0, 0.05, 0.0, -0.1])  # at the limits: unchanged
    assert saturate_twist(inside, limits) is inside
    assert saturate_twist(inside / 2.0, limits) == pytest.approx(inside / 2.0, rel=0, abs=0)  # below: unchanged
