"""The replay's position streamer on its own: its peak ratios recomputed from the reference it
streams, its limits (the scale of the velocity and acceleration limits), its reset, and the
feed-forward command against MuJoCo's own actuator model (the command is the ctrl whose
actuator force is the inverse dynamics of the reference)."""

import mujoco
import numpy as np
import pytest

from psvs_sim.sim.world import build_world
from psvs_sim.teach.streamer import PositionStreamer

CYCLE, DT = 0.028, 0.002


def _stream(streamer, q0, targets):
    """The reference (q, qd, qdd) after every physics step while the streamer follows ``targets``."""
    streamer.reset(q0)
    ref = []
    for q, qd, qdd in targets:
        streamer.set_target(q, qd, qdd)
        for _ in range(round(CYCLE / DT)):
            streamer.step()
            ref.append((streamer.q.copy(), streamer.qd.copy(), streamer.qdd.copy()))
    return [np.array(x) for x in zip(*ref)]


@pytest.fixture(scope="module")
def world():
    return build_world()


def test_peaks_are_those_of_the_streamed_reference(world, kin):
    lim = kin.limits
    streamer = PositionStreamer(world, lim, CYCLE, DT)
    assert streamer.feedforward is True  # the documented default
    q0 = world.q.copy()
    # a step far beyond one cycle's reach in joints 0 and 2: the limits (scaled by 0.95) bind
    far = q0 + np.array([1.5, 0.0, -1.0, 0.0, 0.0, 0.0])
    q, qd, qdd = _stream(streamer, q0, [(far, np.zeros(6), np.zeros(6))] * 200)
    prev = np.vstack([np.zeros((1, 6)), qdd[:-1]])
    want = {"velocity": np.max(np.abs(qd) / lim.velocity), "acceleration": np.max(np.abs(qdd) / lim.acceleration),
            "jerk": np.max(np.abs(qdd - prev) / (DT * lim.jerk))}
    for key, value in want.items():  # the same operations in the same order: equal to the last bit
        assert streamer.peak_reference[key] == value, key
    # the scale: velocity and acceleration stay within 0.95 of the limits, and the time-optimal
    # motion runs at one of them
    assert want["velocity"] <= 0.95 + 1e-9 and want["acceleration"] <= 0.95 + 1e-9
    assert max(want["velocity"], want["acceleration"]) > 0.94
    assert want["jerk"] <= 1.0 + 1e-9
    # a target velocity beyond the limit (clipped to 0.95 of it) on a target out of reach: the
    # reference runs at exactly 0.95 of the velocity limit
    fast = (q0 + np.array([2.0, 0, 0, 0, 0, 0]), np.array([10.0, 0, 0, 0, 0, 0]), np.zeros(6))
    _, qd, _ = _stream(streamer, q0, [fast] * 200)
    assert np.max(np.abs(qd[:, 0])) / lim.velocity[0] == pytest.approx(0.95, abs=1e-9)
    streamer.reset(q0)  # a reset forgets the peaks and stands still until a target comes
    assert streamer.peak_reference == {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
    streamer.step()
    assert np.array_equal(streamer.q, q0) and not streamer.qd.any() and streamer.peak_reference["velocity"] == 0.0


def test_the_feedforward_command_makes_the_actuators_apply_the_inverse_dynamics(world, kin):
    streamer = PositionStreamer(world, kin.limits, CYCLE, DT)
    q0 = world.q.copy()
    streamer.reset(q0)
    streamer.set_target(q0 + 0.02, np.full(6, 0.05), np.zeros(6))
    for _ in range(5):
        ctrl = streamer.step()
    m = world.model
    d = mujoco.MjData(m)
    d.qpos[world.qpos_adr], d.qvel[world.dof_adr], d.qacc[world.dof_adr] = streamer.q, streamer.qd, streamer.qdd
    mujoco.mj_inverse(m, d)
    wanted = d.qfrc_inverse[world.dof_adr].copy()
    d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)  # the position actuators' force at the reference state with this ctrl
    np.testing.assert_allclose(d.actuator_force, wanted, rtol=1e-9, atol=1e-9)
    assert np.abs(wanted).max() > 0.1  # gravity and inertia: forces the check can see
    plain = PositionStreamer(world, kin.limits, CYCLE, DT, feedforward=False)
    plain.reset(q0)
    plain.set_target(q0 + 0.02, np.full(6, 0.05), np.zeros(6))
    assert np.array_equal(plain.step(), plain.q)  # without feed-forward the command is the reference
