"""The compiled world (:mod:`psvs_sim.sim.world`) against a second model of the same robot: the
flange and camera poses MuJoCo gives at a joint state against Pinocchio's forward kinematics of
the robot file, the TOB's mocap pose against the pose set, the LEDs where the target puts them,
and the world's indices against the compiled model's joints and actuators."""

import mujoco
import numpy as np
import pytest

from psvs_sim.errors import ModelError
from psvs_sim.geometry import make_pose, state_to_pose
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.robot import Kinematics
from psvs_sim.sim import world as world_module
from psvs_sim.sim.world import MOUNT_BODY, TOB_BODY, build_world
from psvs_sim.targets import LedTarget

Q = np.array([0.3, -0.4, 0.5, 0.2, -0.6, 0.7])


@pytest.fixture(scope="module")
def default_world():
    return build_world()


def test_the_default_world_has_the_puma761_the_default_psvs_and_tob(default_world):
    w = default_world
    assert w.robot == "puma761" and w.n_joints == 6
    np.testing.assert_array_equal(w.config.T_flange_cam, PSVSConfig().T_flange_cam)
    assert w.target == LedTarget()
    m = w.model
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == 6 == m.nu
    np.testing.assert_array_equal(w.qpos_adr, m.jnt_qposadr[hinges])
    np.testing.assert_array_equal(w.dof_adr, m.jnt_dofadr[hinges])
    assert w.mount_body == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, MOUNT_BODY) > 0
    tob = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TOB_BODY)
    assert w.mocap_id == m.body_mocapid[tob] >= 0
    # the robot's scene file (models/puma761/scene.xml), not its bare robot file: its camera and light
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "overview") >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_LIGHT, "key") >= 0


@pytest.mark.parametrize("robot", ["puma761", "puma560"])
def test_joint_state_sets_the_arm_and_flange_where_pinocchio_puts_it(robot):
    w = build_world(robot)
    kin = Kinematics(robot)
    T_tob = state_to_pose([500, -100, 200, 170, 10, -30])
    w.set_tob_pose(T_tob)
    w.data.time = 3.0
    w.data.qacc[:] = 1.0
    for q, qd in ((Q, None), (-0.5 * Q, np.arange(1.0, 7.0) / 10)):
        w.set_joint_state(q, qd)
        np.testing.assert_array_equal(w.q, q)
        np.testing.assert_array_equal(w.qd, np.zeros(6) if qd is None else qd)
        np.testing.assert_array_equal(w.data.ctrl, q)  # the actuators hold the state
        assert w.data.time == 0.0  # the rest of the state is reset
        np.testing.assert_allclose(w.T_world_tob, T_tob, atol=1e-12)  # the TOB stays where it was
        np.testing.assert_allclose(w.T_world_flange(), kin.forward(q), atol=1e-9)
        np.testing.assert_allclose(w.T_world_cam(), kin.forward(q) @ w.config.T_flange_cam, atol=1e-9)


def test_tob_pose_round_trips_and_places_the_leds(default_world):
    w = default_world
    leds = w.target.led_positions()
    for state in ([400, 50, 100, 180, 0, 0], [-300, 200, 350, 20, -40, 125]):
        T = state_to_pose(state)
        w.set_tob_pose(T)
        np.testing.assert_allclose(w.T_world_tob, T, atol=1e-12)
        np.testing.assert_allclose(w.data.mocap_pos[w.mocap_id], T[:3, 3], atol=0)
        mujoco.mj_kinematics(w.model, w.data)
        for i in range(3):
            g = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_GEOM, f"{TOB_BODY}_led{i}")
            np.testing.assert_allclose(w.data.geom_xpos[g], T[:3, :3] @ leds[i] + T[:3, 3], atol=1e-12)


def test_a_given_config_target_and_extras_are_built_in():
    T_fc = make_pose(np.eye(3), [0.0, 0.01, 0.12])
    config = PSVSConfig(T_flange_cam=T_fc)
    target = LedTarget(base_m=0.05, height_m=0.04)
    added = []

    def extras(spec):
        added.append(spec)
        spec.worldbody.add_body(name="piece", pos=[0.5, 0.0, 0.1])

    w = build_world("puma761", config, target, extras)
    assert w.config is config and w.target is target and len(added) == 1
    assert mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, "piece") >= 0
    w.set_joint_state(Q)
    np.testing.assert_allclose(w.T_world_cam(), Kinematics("puma761").forward(Q) @ T_fc, atol=1e-9)
    w.set_tob_pose(np.eye(4))
    mujoco.mj_kinematics(w.model, w.data)
    g = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_GEOM, f"{TOB_BODY}_led1")
    np.testing.assert_allclose(w.data.geom_xpos[g], target.led_positions()[1], atol=1e-12)


def _loose_box(spec):
    """A task object lying free in the scene (a free joint, no actuator), like a piece on the table."""
    b = spec.worldbody.add_body(name="loose", pos=[0.6, 0.0, 0.3], mass=0.2, inertia=[1e-3, 1e-3, 1e-3],
                                explicitinertial=True)
    b.add_freejoint(name="loose_free")


def test_a_free_object_is_not_an_arm_joint():
    w = build_world(extras=_loose_box)
    free = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_JOINT, "loose_free")
    assert w.n_joints == 6 and w.model.njnt == 7
    assert w.model.jnt_qposadr[free] not in w.qpos_adr and w.model.jnt_dofadr[free] not in w.dof_adr
    w.set_joint_state(Q)
    np.testing.assert_allclose(w.T_world_flange(), Kinematics("puma761").forward(Q), atol=1e-9)


def test_joint_and_actuator_counts_compare_by_value():
    """251 actuated hinges more: 257 joints and 257 actuators (counts past CPython's cache of
    small ints, so two equal counts are two objects) build."""
    def extras(spec):
        for i in range(251):
            b = spec.worldbody.add_body(name=f"fin{i}", pos=[2.0 + 0.1 * i, 2.0, 0.5], mass=0.1,
                                        inertia=[1e-3, 1e-3, 1e-3], explicitinertial=True)
            b.add_joint(name=f"fin{i}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE)
            spec.add_actuator(name=f"fin{i}_act", target=f"fin{i}_hinge", trntype=mujoco.mjtTrn.mjTRN_JOINT)

    w = build_world(extras=extras)
    assert w.n_joints == w.model.nu == 257


def test_an_extra_joint_without_an_actuator_is_refused():
    def extras(spec):
        b = spec.worldbody.add_body(name="swing", pos=[1.0, 1.0, 0.5], mass=0.1, inertia=[1e-3, 1e-3, 1e-3],
                                    explicitinertial=True)
        b.add_joint(name="swing_hinge", type=mujoco.mjtJoint.mjJNT_HINGE)

    with pytest.raises(ModelError, match="7 joints and 6 actuators"):
        build_world(extras=extras)


def test_an_extra_actuator_without_an_arm_joint_is_refused():
    def extras(spec):
        spec.worldbody.add_site(name="thruster_site", pos=[1.0, 1.0, 0.5])
        spec.add_actuator(name="thruster", target="thruster_site", trntype=mujoco.mjtTrn.mjTRN_SITE)

    with pytest.raises(ModelError, match="6 joints and 7 actuators"):
        build_world(extras=extras)


def test_a_scene_without_the_mount_body_is_refused(monkeypatch, tmp_path):
    path = tmp_path / "scene.xml"
    path.write_text("<mujoco><worldbody><body name='other'><geom size='0.1'/></body></worldbody></mujoco>")
    monkeypatch.setattr(world_module, "model_path", lambda robot, scene=False: path)
    with pytest.raises(ModelError, match="'puma761' has no body 'psvs_mount'"):
        build_world()
