"""``psvs-sim info``: the robot, its reach and limits, the model files in use, library versions."""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.fileio import to_json
from psvs_sim.provenance import library_versions
from psvs_sim.robot import DEFAULT_ROBOT, Kinematics, ROBOTS, model_path
from psvs_sim.robot.workspace import reach_m


def add_arguments(p) -> None:
    p.add_argument("--robot", default=None, help="puma761 (default, the paper's arm) or puma560")
    p.add_argument("--json", action="store_true", help="print JSON for machines")


def collect(robot: str) -> dict:
    kin = Kinematics(robot)
    lim = kin.limits
    deg = lambda a: np.round(np.degrees(a), 6).tolist()  # noqa: E731
    return {
        "robot": robot,
        "dof": kin.nq,
        "reach_m": round(reach_m(kin), 6),
        "joint_limits_deg": {"lower": deg(lim.lower), "upper": deg(lim.upper)},
        "velocity_limits_deg_s": deg(lim.velocity),
        "acceleration_limits_deg_s2": deg(lim.acceleration),
        "jerk_limits_deg_s3": deg(lim.jerk),
        "robot_mjcf": str(model_path(robot)),
        "scene_mjcf": str(model_path(robot, scene=True)),
        "versions": library_versions(),
    }


def run(args) -> int:
    robot = args.robot or DEFAULT_ROBOT
    if robot not in ROBOTS:
        raise InvalidInputError(f"--robot must be one of {list(ROBOTS)}, got {robot!r}")
    info = collect(robot)
    if args.json:
        print(to_json(info), end="")
        return 0
    lim = info["joint_limits_deg"]
    lines = [f"robot       {info['robot']} ({info['dof']} joints; default {DEFAULT_ROBOT}, available {', '.join(ROBOTS)})",
             f"reach       {info['reach_m']:.3f} m (flange from the shoulder)",
             "joint       lower deg   upper deg   max deg/s   max deg/s^2   max deg/s^3"]
    for i in range(info["dof"]):
        lines.append(f"joint{i + 1:<6d}{lim['lower'][i]:9.1f}   {lim['upper'][i]:9.1f}   {info['velocity_limits_deg_s'][i]:9.1f}"
                     f"   {info['acceleration_limits_deg_s2'][i]:11.1f}   {info['jerk_limits_deg_s3'][i]:11.1f}")
    lines += [f"robot MJCF  {info['robot_mjcf']}", f"scene MJCF  {info['scene_mjcf']}",
              "versions    " + ", ".join(f"{k} {v}" for k, v in info["versions"].items())]
    print("\n".join(lines))
    return 0
