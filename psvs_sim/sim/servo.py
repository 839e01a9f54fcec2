"""The PBVS servo on the simulated arm: controller, set-up of a scenario, and a recorded run.

Paradigm 1 (paper Section VI-E, Figs. 14-16; the bundled scenario ``paradigm1``): the arm
starts at the paper's initial state (flange pose in the base frame), the TOB is fixed where
the paper's final state is the servo goal, ``T_base_tob = T_base_flange_final T_flange_cam
T_cam_tob_desired`` with the TOB frame parallel to the camera frame 550 mm along the camera
Z axis, and the camera mount is aimed so that the TOB is centred at the start
(:func:`psvs_sim.scenario.placement.aimed_hand_eye`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from psvs_sim.control.pbvs import pbvs_error, pbvs_twist_unchecked, saturate_twist
from psvs_sim.geometry import make_pose, pose_error, pose_to_state, state_to_pose
from psvs_sim.progress import Progress
from psvs_sim.scenario import Scenario, load_scenario
from psvs_sim.scenario.placement import aimed_hand_eye
from psvs_sim.sim.loop import ServoLoop
from psvs_sim.sim.session import Session, build_session

PAPER_INITIAL_STATE = (25.125, 1050.125, 299.875, 160.005, 0.003, 9.992)
PAPER_FINAL_STATE = (125.000, 1126.500, 121.375, 162.971, 1.293, 0.405)
D_DESIRED_M = 0.550
#: The servo goal: TOB frame parallel to the camera frame, 550 mm along the camera Z axis.
T_CAM_TOB_DESIRED = make_pose(t=[0.0, 0.0, D_DESIRED_M])
#: Statuses of a frame whose pose the controller may use.
USABLE = ("found",)
#: PBVS gain of paradigm 1 and the servo's twist limits (m/s x3, rad/s x3; the twist is
#: scaled as a whole to respect them). The PUMA 761's jerk limits (about 0.8 rad/s^3, the
#: Lin-Chang-Luh benchmark) make the joints take about a second to change speed; near the
#: outstretched posture of the paper's states a fast twist needs large joint speeds, the
#: joints then lag the command unequally, the camera leaves its straight path and the TOB
#: its +-11 degree field of view. A gain of 1 with 50 mm/s and 0.05 rad/s keeps the lag small.
DEFAULT_GAIN = 1.0
TWIST_LIMITS = np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05])


def paradigm1_hand_eye(T_flange_cam: np.ndarray) -> np.ndarray:
    """The camera mount of paradigm 1: ``T_flange_cam``'s camera position, aimed at the TOB
    from the paper's initial state."""
    return aimed_hand_eye(T_flange_cam, state_to_pose(PAPER_INITIAL_STATE), state_to_pose(PAPER_FINAL_STATE),
                          T_CAM_TOB_DESIRED)


class PBVSController:
    """PBVS on the newest frame -> camera twist -> joint velocities; brakes when the TOB is lost."""

    def __init__(self, resolver, gain=DEFAULT_GAIN, T_cam_tob_desired=T_CAM_TOB_DESIRED, twist_limits=TWIST_LIMITS):
        self.resolver, self.gain, self.desired, self.twist_limits = resolver, gain, T_cam_tob_desired, twist_limits
        self.twist = np.zeros(6)

    def act(self, loop: ServoLoop) -> bool:
        """Command the loop for its next cycle; returns whether the target was tracked."""
        res = loop.frame.result
        if res.status not in USABLE:
            self.twist = np.zeros(6)
            loop.stop()
            return False
        self.twist = saturate_twist(pbvs_twist_unchecked(res.T_cam_tob, self.desired, self.gain), self.twist_limits)
        loop.command(self.resolver.joint_velocities_unchecked(loop.world.q, self.twist))
        return True


@dataclass
class ServoSetup(Session):
    """A session with the PBVS controller of a servo run."""

    controller: PBVSController | None = None


def servo_setup(scenario: Scenario, gain=DEFAULT_GAIN, rgb_images: bool = False, track_peaks: bool = True,
                extras=None, motion=None, hooks=()) -> ServoSetup:
    """The scenario's session with a PBVS controller (its resolver has the believed hand-eye transform)."""
    setup = build_session(scenario, extras=extras, motion=motion, hooks=hooks, track_peaks=track_peaks,
                          rgb_images=rgb_images, session_class=ServoSetup)
    setup.controller = PBVSController(setup.resolver, gain, setup.T_cam_tob_desired)
    return setup


def paradigm1_setup(mode: str = "fast", noise: bool = True, timing=None, gain=DEFAULT_GAIN,
                    config=None, rgb_images: bool = False, track_peaks: bool = True, extras=None) -> ServoSetup:
    """Paradigm 1 (the bundled scenario) with the sensor ``mode``/``noise``, ``timing`` and PSVS
    ``config`` changed: world, arm at the paper's initial state (IK), TOB at the goal placement.

    ``extras(spec)`` adds task objects to the scene before it is compiled (see :func:`build_world`).
    """
    changes = {"sensor": {"mode": mode, "noise": bool(noise)}}
    if timing is not None:
        changes["timing"] = timing.to_dict()
    if config is not None:
        changes["psvs"] = config.to_dict()
    return servo_setup(load_scenario("paradigm1", **changes), gain=gain, rgb_images=rgb_images,
                       track_peaks=track_peaks, extras=extras)


#: Columns of the run log (one row per control cycle); units in the names.
LOG_COLUMNS = (
    ["cycle", "time_s", "status", "frame_index", "frame_age_s"]
    + [f"{a}_mm" for a in "xyz"] + [f"th{a}_deg" for a in "xyz"]  # flange state (paper's vector)
    + [f"v{a}_mm_s" for a in "xyz"] + [f"w{a}_deg_s" for a in "xyz"]  # flange twist, base axes
    + [f"est_err_t{a}_mm" for a in "xyz"] + [f"est_err_r{a}_deg" for a in "xyz"]
    + ["true_pos_err_mm", "true_rot_err_deg"]
    + [f"cam_v{a}_mm_s" for a in "xyz"] + [f"cam_w{a}_deg_s" for a in "xyz"]  # commanded camera twist
    + [f"q{i}_rad" for i in range(1, 7)] + [f"qd{i}_rad_s" for i in range(1, 7)]
)


@dataclass
class ServoRun:
    """The record of a servo run: one log row per cycle, summary figures, first/last images."""

    rows: list
    summary: dict
    initial_image: np.ndarray | None
    final_image: np.ndarray | None

    def column(self, name: str) -> np.ndarray:
        i = LOG_COLUMNS.index(name)
        return np.array([r[i] for r in self.rows], dtype=float)


def run_servo(setup: ServoSetup, duration_s: float = 20.0, seed: int = 0, tol_mm: float = 0.5, tol_deg: float = 0.2,
              settle_s: float = 1.0, progress: bool = True, images: bool = True) -> ServoRun:
    """Run the PBVS servo until converged for ``settle_s`` (within tolerance) or ``duration_s``.

    Converged: the flange is within ``tol_mm`` and ``tol_deg`` of the goal (true pose);
    ``convergence_time_s`` is the time after which it stays there until the end.
    """
    loop, world, ctl = setup.loop, setup.world, setup.controller
    q0 = setup.start_q(np.random.default_rng(seed))
    ik = setup.initial_ik if setup.q0 is not None else None
    setup.reset(q0, seed)
    initial_image = setup.complex_image() if images else None
    rows, inside_since = [], None
    n_cycles = int(round(duration_s / loop.timing.control_dt))
    lost_cycles, was_tracked = 0, True
    bar = Progress("servo", n_cycles, unit="cycles", enabled=progress)
    t_wall = time.perf_counter()
    for _ in range(n_cycles + 1):
        row = _log_row(setup, loop)
        rows.append(row)
        pos_err, rot_err = row[LOG_COLUMNS.index("true_pos_err_mm")], row[LOG_COLUMNS.index("true_rot_err_deg")]
        inside = pos_err < tol_mm and rot_err < tol_deg
        inside_since = (inside_since if inside_since is not None else loop.time) if inside else None
        if inside_since is not None and loop.time - inside_since >= settle_s:
            break
        if loop.cycle == n_cycles:
            break
        tracked = ctl.act(loop)
        lost_cycles += not tracked
        if tracked != was_tracked:
            what = "found again, servoing" if tracked else f"lost ({loop.frame.result.status}), braking to rest"
            bar.note(f"t = {loop.time:6.2f} s, target {what}")
        was_tracked = tracked
        row[LOG_COLUMNS.index("cam_vx_mm_s"):LOG_COLUMNS.index("cam_wz_deg_s") + 1] = list(
            np.concatenate([ctl.twist[:3] * 1e3, np.degrees(ctl.twist[3:])]))
        loop.run_cycle()
        bar.update(text=f"t = {loop.time:.2f} s, error {pos_err:.3f} mm {rot_err:.3f} deg, {loop.frame.result.status}")
    bar.close()
    wall = time.perf_counter() - t_wall
    final_image = setup.complex_image() if images else None
    pos_err, rot_err = pose_error(world.T_world_flange(), setup.T_world_flange_goal)
    converged = inside_since is not None
    summary = {
        "converged": bool(converged),
        "convergence_time_s": float(inside_since) if converged else None,
        "cycles": int(loop.cycle),
        "sim_time_s": float(loop.time),
        "wall_time_s": float(wall),
        "realtime_factor": float(loop.time / wall) if wall > 0 else None,
        "final_position_error_mm": pos_err * 1e3,
        "final_orientation_error_deg": float(np.degrees(rot_err)),
        "final_state": [float(x) for x in pose_to_state(world.T_world_flange())],
        "goal_state": list(setup.scenario.goal_flange_state_mm_deg),
        "initial_state": [float(x) for x in pose_to_state(setup.kin.forward(q0))],
        "paper_initial_state": list(PAPER_INITIAL_STATE),
        "initial_ik_position_error_mm": None if ik is None else float(ik.position_error_m * 1e3),
        "initial_ik_orientation_error_deg": None if ik is None else float(np.degrees(ik.orientation_error_rad)),
        "max_joint_velocity_ratio": float(loop.peak_velocity_ratio),
        "max_joint_acceleration_ratio": float(loop.peak_acceleration_ratio),
        "lost_cycles": int(lost_cycles),
        "frames_processed": int(loop.frames_processed),
        "tolerance_mm": tol_mm,
        "tolerance_deg": tol_deg,
        "mode": loop.sensor.mode,
        "timing": loop.timing.to_dict(),
        "T_flange_cam": world.config.T_flange_cam.tolist(),
        "scenario": setup.scenario.name,
        "frames_dropped": int(loop.frames_dropped),
        "T_base_tob": world.T_world_tob.tolist(),
    }
    return ServoRun(rows, summary, initial_image, final_image)


def _log_row(setup: ServoSetup, loop: ServoLoop) -> list:
    world, kin = setup.world, setup.kin
    q, qd = world.q.copy(), world.qd.copy()
    T_wf, J = kin.frame_pose_and_jacobian(q, "flange")
    tw = J @ qd
    res = loop.frame.result
    if res.status in USABLE:
        e, _ = pbvs_error(res.T_cam_tob, setup.controller.desired)
        est = list(np.concatenate([e[:3] * 1e3, np.degrees(e[3:])]))
    else:
        est = [float("nan")] * 6
    pos_err, rot_err = pose_error(world.T_world_flange(), setup.T_world_flange_goal)
    return (
        [loop.cycle, loop.time, res.status, loop.frame.index, loop.frame_age_s]
        + list(pose_to_state(T_wf))
        + list(tw[:3] * 1e3) + list(np.degrees(tw[3:]))
        + est
        + [pos_err * 1e3, float(np.degrees(rot_err))]
        + [0.0] * 6
        + list(q) + list(qd)
    )
