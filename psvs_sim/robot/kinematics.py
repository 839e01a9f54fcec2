"""Kinematics and rigid-body dynamics of the arm with Pinocchio, built from the SAME MJCF file
that MuJoCo simulates (``pinocchio.buildModelFromMJCF``; no second hand-written model).

Frames are the MJCF bodies and sites (``base``, ``link1``..``link6``, ``psvs_mount``,
``dh_frame1``..``dh_frame6``, ``flange``, ``tool``). Poses are in the robot base frame
(= world = DH frame 0). Jacobians are world-aligned with rows [linear; angular], the
convention of MuJoCo's ``mj_jacSite`` (Pinocchio's ``LOCAL_WORLD_ALIGNED``). The mass
matrix includes the joint armature (motor inertia through the gears), as MuJoCo's does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from psvs_sim.errors import InvalidInputError, ModelError
from psvs_sim.robot.model import DEFAULT_ROBOT, ROBOTS, JointLimits, load_limits, model_path, read_limits_file
from psvs_sim.validation import finite_array, finite_vector, pose_matrix

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL
_FRAME_TYPES = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)


class Kinematics:
    """Pinocchio model of a shipped robot (``"puma761"``, ``"puma560"``) or of an MJCF robot file.

    For a file that is not a shipped model, pass ``limits`` (a :class:`JointLimits`) or put a
    ``limits.json`` beside it. ``T_flange_tool`` moves the ``tool`` frame (default: the flange),
    matching :func:`psvs_sim.robot.load_spec` on the MuJoCo side.

    Attributes: ``nq``, ``limits`` (:class:`JointLimits`), ``frame_names``, ``home`` (the
    model's ``home`` keyframe, or mid-range), ``model``/``data`` (Pinocchio), ``mjcf_path``.
    """

    def __init__(self, robot_or_mjcf_path=DEFAULT_ROBOT, *, limits: JointLimits | None = None,
                 T_flange_tool=None):
        if isinstance(robot_or_mjcf_path, str) and robot_or_mjcf_path in ROBOTS:
            path = model_path(robot_or_mjcf_path)
            limits = limits or load_limits(robot_or_mjcf_path)
        else:
            path = Path(robot_or_mjcf_path)
            if not path.is_file():
                raise ModelError(f"robot must be one of {list(ROBOTS)} or an MJCF file; no such file: {path}")
            if limits is None:
                limits = _limits_beside(path)
        self.mjcf_path = path
        try:
            self.model = pin.buildModelFromMJCF(str(path))
        except Exception as exc:  # the parser raises plain RuntimeError/ValueError
            raise ModelError(f"Pinocchio cannot read {path} ({exc}); it must be a robot file "
                             "(one top-level body, no <include>), not a scene") from None
        self.nq = int(self.model.nq)
        if limits.n != self.nq:
            raise ModelError(f"limits have {limits.n} joints but {path} has {self.nq}")
        self.limits = limits
        self._frame_ids = {f.name: i for i, f in enumerate(self.model.frames) if f.type in _FRAME_TYPES}
        self.frame_names = tuple(self._frame_ids)
        # Pinocchio reads the MJCF keyframes; "home" seeds the IK (the natural arm branch)
        refs = self.model.referenceConfigurations
        self.home = np.array(refs["home"]) if "home" in refs else 0.5 * (limits.lower + limits.upper)
        if T_flange_tool is not None:
            self._set_tool(pose_matrix(T_flange_tool, "T_flange_tool"))
        self.data = self.model.createData()

    def _set_tool(self, T_flange_tool: np.ndarray) -> None:
        for name in ("flange", "tool"):
            if name not in self._frame_ids:
                raise ModelError(f"{self.mjcf_path} has no site {name!r}; cannot place the tool")
        flange = self.model.frames[self._frame_ids["flange"]]
        tool = self.model.frames[self._frame_ids["tool"]]
        tool.placement = flange.placement * pin.SE3(T_flange_tool[:3, :3], T_flange_tool[:3, 3])
        self.model.frames[self._frame_ids["tool"]] = tool

    # --- input checks -------------------------------------------------------------------
    def check_q(self, q) -> np.ndarray:
        return finite_vector(q, f"q (joint angles, rad, {self.nq} values)", self.nq)

    def frame_id(self, frame: str) -> int:
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise InvalidInputError(f"unknown frame {frame!r}; valid frames: {list(self.frame_names)}") from None

    # --- kinematics ---------------------------------------------------------------------
    def forward(self, q, frame: str = "flange") -> np.ndarray:
        """``T_base_frame`` (4x4, metres) at joint angles ``q``."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.check_q(q))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous.copy()

    def forward_many(self, qs, frame: str = "flange") -> np.ndarray:
        """:meth:`forward` at each row of ``qs`` (N, nq): (N, 4, 4), the input checked once."""
        fid = self.frame_id(frame)
        qs = np.ascontiguousarray(finite_array(qs, f"q (joint angles, rad, N x {self.nq})", (None, self.nq)))
        out = np.empty((len(qs), 4, 4))
        for i in range(len(qs)):
            pin.forwardKinematics(self.model, self.data, qs[i])
            out[i] = pin.updateFramePlacement(self.model, self.data, fid).homogeneous
        return out

    def jacobian(self, q, frame: str = "flange") -> np.ndarray:
        """(6, nq) world-aligned Jacobian [linear; angular] of the frame origin."""
        fid = self.frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, self.check_q(q), fid, _WORLD_ALIGNED).copy()

    def frame_pose_and_jacobian(self, q, frame: str = "flange") -> tuple[np.ndarray, np.ndarray]:
        """Both ``forward`` and ``jacobian`` from one kinematics pass (the control loop's call)."""
        fid = self.frame_id(frame)
        return self.pose_and_jacobian_unchecked(self.check_q(q), fid)

    def pose_and_jacobian_unchecked(self, q: np.ndarray, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`frame_pose_and_jacobian` without input checks, for per-cycle callers whose
        ``q`` is a finite float (nq,) array and ``frame_id`` comes from :meth:`frame_id`."""
        pin.computeJointJacobians(self.model, self.data, q)
        # both are new arrays (Pinocchio returns them by value), not views of self.data
        T = pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous
        return T, pin.getFrameJacobian(self.model, self.data, frame_id, _WORLD_ALIGNED)

    def local_jacobian_unchecked(self, q: np.ndarray, frame_id: int) -> np.ndarray:
        """(6, nq) Jacobian [linear; angular] of the frame in its own axes (Pinocchio's
        ``LOCAL``), without input checks (``q`` as for :meth:`pose_and_jacobian_unchecked`)."""
        return pin.computeFrameJacobian(self.model, self.data, q, frame_id, _LOCAL)

    # --- dynamics -----------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix (nq, nq), armature included."""
        M = pin.crba(self.model, self.data, self.check_q(q))
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, q) -> np.ndarray:
        """Joint torques (N m) that hold the arm against gravity at ``q``."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)).copy()


def _limits_beside(path: Path) -> JointLimits:
    beside = path.parent / "limits.json"
    if not beside.is_file():
        raise ModelError(f"no joint limits for {path}: pass limits= or put a limits.json beside it")
    return read_limits_file(beside)
