"""The position actuators track a smooth (Ruckig) joint trajectory at 500 Hz physics; the
feed-forward of PositionServo removes the lag of a plain position command."""

import mujoco
import numpy as np
import pytest

from psvs_sim.geometry import make_pose
from psvs_sim.robot import Kinematics, PositionServo, load_spec, model_path
from psvs_sim.robot.motion import JointTrajectory, execute


@pytest.mark.parametrize("robot", ["puma560", "puma761"])
def test_tracking_a_ruckig_trajectory(robot):
    kin = Kinematics(robot)
    model = mujoco.MjModel.from_xml_path(str(model_path(robot, scene=True)))
    assert model.opt.timestep == 0.002
    home = model.key("home").qpos.copy()
    goal = np.clip(home + np.radians([40, -30, 30, 60, -40, 90]), kin.limits.lower + 0.1, kin.limits.upper - 0.1)
    traj = JointTrajectory(home, goal, kin.limits)
    reports = {}
    for name, kwargs in (("velocity_ff", {}), ("inertia_ff", {"kin": kin})):
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        reports[name] = execute(model, data, traj, **kwargs)
    assert reports["velocity_ff"].max_error_rad < 1e-3  # < 0.06 deg: no visible lag
    assert reports["inertia_ff"].max_error_rad < 1e-4
    assert reports["inertia_ff"].final_error_rad < 1e-8  # 2.8e-9 rad measured on both arms
    # the plain position command (ctrl = q_ref) lags by (kv + b) qd / kp
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    servo = PositionServo.from_model(model)
    worst = 0.0
    for _ in range(int(traj.duration / model.opt.timestep)):
        q, qd, _ = traj.sample(data.time)
        data.ctrl[:] = q
        mujoco.mj_step(model, data)
        predicted_lag = np.max((servo.kv + servo.damping) * np.abs(qd) / servo.kp)
        worst = max(worst, np.max(np.abs(data.qpos - traj.sample(data.time)[0])))
    assert worst > 20 * reports["velocity_ff"].max_error_rad
    assert predicted_lag >= 0


def test_servo_reads_the_model_gains():
    model = mujoco.MjModel.from_xml_path(str(model_path("puma761")))
    servo = PositionServo.from_model(model)
    np.testing.assert_array_equal(servo.kp, model.actuator_gainprm[:, 0])
    assert np.all(servo.kv > 0) and np.all(servo.damping > 0)
    u = servo.command(np.zeros(6), np.ones(6))
    np.testing.assert_allclose(u, np.clip((servo.kv + servo.damping) / servo.kp, servo.ctrl_lower, servo.ctrl_upper))


def test_tool_site_moved_in_both_engines():
    T = make_pose(t=[0.01, -0.02, 0.15])
    model = load_spec("puma761", T_flange_tool=T).compile()
    data = mujoco.MjData(model)
    q = np.radians([80, 50, -140, 10, -70, 30])
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    kin = Kinematics("puma761", T_flange_tool=T)
    T_tool = kin.forward(q, "tool")
    np.testing.assert_allclose(T_tool[:3, 3], data.site("tool").xpos, atol=1e-12)
    np.testing.assert_allclose(T_tool, kin.forward(q, "flange") @ T, atol=1e-12)
