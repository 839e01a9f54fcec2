"""The envs' action rule (:func:`psvs_sim.sim.actions.apply_action`) on the paper's set-up:
what reaches the loop for each kind of action, checked against the camera Jacobian (the
twist a joint velocity makes) and the joint limits."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.sim.actions import apply_action
from psvs_sim.sim.servo import paradigm1_setup

SCALE = np.array([0.05, 0.04, 0.03, 0.02, 0.1, 0.06])
VLIM = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])


class Recorder:
    """The loop as apply_action sees it: its world, command and stop (recorded)."""

    def __init__(self, world):
        self.world, self.commands, self.stops = world, [], 0

    def command(self, qd):
        self.commands.append(np.array(qd, dtype=float))

    def stop(self):
        self.stops += 1


@pytest.fixture(scope="module")
def setup():
    s = paradigm1_setup("fast", noise=False)
    s.loop.reset(s.q0, s.T_world_tob, 0)
    return s


def camera_twist(resolver, q, qd):
    """The camera-frame twist (v, w) the joint velocities qd make at q."""
    T, J = resolver.camera_pose_and_jacobian(q)
    R = T[:3, :3]
    tw = J @ qd
    return np.concatenate([R.T @ tw[:3], R.T @ tw[3:]])


def test_twist_actions_move_the_camera_by_the_scaled_clipped_twist(setup):
    rec = Recorder(setup.world)
    q = setup.world.q
    for action, expect in (([0.5, -0.25, 1.0, -1.0, 0.1, 0.0], [0.5, -0.25, 1.0, -1.0, 0.1, 0.0]),
                           ([3.0, -7.0, 1.5, -1.01, 0.2, 0.9], [1.0, -1.0, 1.0, -1.0, 0.2, 0.9])):
        a, nonfinite = apply_action(rec, setup.resolver, np.array(action, dtype=np.float32), "twist", SCALE, VLIM)
        assert not nonfinite and a.dtype == np.float64
        np.testing.assert_allclose(a, expect, rtol=1e-7)
        # far from singularities and limits the DLS is exact: J qd is the asked twist
        np.testing.assert_allclose(camera_twist(setup.resolver, q, rec.commands[-1]), np.array(expect) * SCALE,
                                   rtol=1e-6, atol=1e-9)
    assert rec.stops == 0


def test_joint_actions_are_the_clipped_fractions_of_the_velocity_limits(setup):
    rec = Recorder(setup.world)
    a, nonfinite = apply_action(rec, setup.resolver, [2.0, -0.5, 0.25, -3.0, 1.0, 0], "joint", SCALE, VLIM)
    assert not nonfinite
    np.testing.assert_array_equal(a, [1.0, -0.5, 0.25, -1.0, 1.0, 0.0])
    np.testing.assert_array_equal(rec.commands[-1], [1.0, -1.0, 0.75, -4.0, 5.0, 0.0])
    # integer and boolean actions are real numbers too
    apply_action(rec, setup.resolver, np.array([1, 0, -1, 2, 0, 0]), "joint", SCALE, VLIM)
    np.testing.assert_array_equal(rec.commands[-1], [1.0, 0.0, -3.0, 4.0, 0.0, 0.0])
    apply_action(rec, setup.resolver, np.array([True, False] * 3), "joint", SCALE, VLIM)
    np.testing.assert_array_equal(rec.commands[-1], [1.0, 0.0, 3.0, 0.0, 5.0, 0.0])


@pytest.mark.parametrize("mode", ["twist", "joint"])
def test_nonfinite_actions_stop_the_loop_and_are_reported(mode, setup):
    for bad in ([np.nan] * 6, [0, 0, np.inf, 0, 0, 0], [0, 0, 0, 0, 0, -np.inf]):
        rec = Recorder(setup.world)
        a, nonfinite = apply_action(rec, setup.resolver, np.array(bad), mode, SCALE, VLIM)
        assert nonfinite and rec.stops == 1 and rec.commands == []
        np.testing.assert_array_equal(a, np.zeros(6))


def test_wrong_actions_are_named(setup):
    rec = Recorder(setup.world)
    for bad, match in ((np.zeros(5), r"shape \(6,\)"), (np.zeros(7), r"shape \(6,\)"), (np.zeros((1, 6)), "shape"),
                       (np.zeros(6) + 1j, "real numbers"),
                       (np.array(["a"] * 6), "real numbers"), (np.array([None] * 6), "real numbers")):
        with pytest.raises(InvalidInputError, match=match):
            apply_action(rec, setup.resolver, bad, "twist", SCALE, VLIM)
    assert rec.commands == [] and rec.stops == 0


def test_a_mode_built_at_run_time_is_the_same_mode(setup):
    # e.g. read from a file: equal to "twist", not the same object
    mode = "".join(["tw", "ist"])
    rec = Recorder(setup.world)
    apply_action(rec, setup.resolver, np.full(6, 0.5), mode, SCALE, VLIM)
    np.testing.assert_allclose(camera_twist(setup.resolver, setup.world.q, rec.commands[-1]), 0.5 * SCALE,
                               rtol=1e-6, atol=1e-9)
