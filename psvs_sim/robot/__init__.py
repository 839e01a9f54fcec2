"""The robot: shipped PUMA models (MJCF for MuJoCo), their joint limits, and kinematics,
dynamics and inverse kinematics with Pinocchio from the same MJCF files."""

from psvs_sim.robot.ik import IKPath, IKResult, solve_ik, solve_ik_path
from psvs_sim.robot.kinematics import Kinematics
from psvs_sim.robot.model import DEFAULT_ROBOT, ROBOTS, JointLimits, load_limits, load_spec, model_path
from psvs_sim.robot.servo import PositionServo

__all__ = ["DEFAULT_ROBOT", "ROBOTS", "IKPath", "IKResult", "JointLimits", "Kinematics", "PositionServo", "load_limits", "load_spec", "model_path", "solve_ik", "solve_ik_path"]
