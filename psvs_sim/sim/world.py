"""The simulated world of the servo experiments, assembled with ``mujoco.MjSpec``.

The robot scene of :mod:`psvs_sim.robot` (arm, table, lights, ``overview`` camera), the PSVS
(virtual cameras ``psvs_left``/``psvs_right`` and housing) on the body ``psvs_mount`` (the
flange frame), and the TOB as the mocap body ``tob``. World frame = robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from psvs_sim.errors import ModelError
from psvs_sim.geometry import make_pose, matrix_to_quat_wxyz, quat_wxyz_to_matrix
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.robot import model_path
from psvs_sim.sensor.psvs_rig import add_psvs
from psvs_sim.sensor.target_models import add_led_target
from psvs_sim.targets import LedTarget

MOUNT_BODY = "psvs_mount"
TOB_BODY = "tob"


@dataclass
class World:
    """A compiled world: the MuJoCo model and data and the indices the loop needs."""

    model: mujoco.MjModel
    data: mujoco.MjData
    robot: str
    config: object  # psvs_sim.optics.PSVSConfig
    target: LedTarget
    qpos_adr: np.ndarray  # qpos indices of the arm joints, in joint order
    dof_adr: np.ndarray  # qvel indices of the arm joints
    mocap_id: int  # the TOB's mocap index
    mount_body: int

    @property
    def n_joints(self) -> int:
        return len(self.qpos_adr)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr]

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self.dof_adr]

    def set_joint_state(self, q, qd=None) -> None:
        """Place the arm at rest (or moving at ``qd``) with the actuators holding ``q``."""
        T_world_tob = self.T_world_tob
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_adr] = q
        self.data.qvel[self.dof_adr] = 0.0 if qd is None else qd
        self.data.ctrl[:] = q
        self.set_tob_pose(T_world_tob)
        mujoco.mj_forward(self.model, self.data)

    @property
    def T_world_tob(self) -> np.ndarray:
        return make_pose(quat_wxyz_to_matrix(self.data.mocap_quat[self.mocap_id]), self.data.mocap_pos[self.mocap_id])

    def set_tob_pose(self, T_world_tob) -> None:
        self.data.mocap_pos[self.mocap_id] = T_world_tob[:3, 3]
        self.data.mocap_quat[self.mocap_id] = matrix_to_quat_wxyz(T_world_tob[:3, :3])

    def T_world_flange(self) -> np.ndarray:
        """The flange (``psvs_mount``) pose from the simulated state (after mj_forward/mj_step)."""
        b = self.mount_body
        return make_pose(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def T_world_cam(self) -> np.ndarray:
        return self.T_world_flange() @ self.config.T_flange_cam


def build_world(robot: str = "puma761", config=None, target: LedTarget | None = None, extras=None) -> World:
    """Compile the scene of ``robot`` with a PSVS (``config``, default ``PSVSConfig()``) and a TOB.

    ``extras(spec)``, when given, adds task objects (e.g. the teach piece) to the
    ``mujoco.MjSpec`` before it is compiled.
    """
    config = PSVSConfig() if config is None else config
    target = LedTarget() if target is None else target
    spec = mujoco.MjSpec.from_file(str(model_path(robot, scene=True)))
    mount = spec.body(MOUNT_BODY)
    if mount is None:
        raise ModelError(f"the scene of robot {robot!r} has no body {MOUNT_BODY!r} for the PSVS")
    add_psvs(mount, config)
    add_led_target(spec, target, name=TOB_BODY)
    if extras is not None:
        extras(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    hinge = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(hinge) != model.nu:
        raise ModelError(f"expected one actuator per arm joint, got {len(hinge)} joints and {model.nu} actuators")
    world = World(
        model=model,
        data=data,
        robot=robot,
        config=config,
        target=target,
        qpos_adr=np.array([model.jnt_qposadr[j] for j in hinge]),
        dof_adr=np.array([model.jnt_dofadr[j] for j in hinge]),
        mocap_id=int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TOB_BODY)]),
        mount_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, MOUNT_BODY),
    )
    return world
