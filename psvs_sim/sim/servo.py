"""The PBVS servo on the simulated arm: controller, paradigm-1 set-up, and a recorded run.

Paradigm 1 (paper Section VI-E, Figs. 14-16): the arm starts at the paper's initial state
(flange pose in the base frame), the TOB is fixed where the paper's final state is the
servo goal, ``T_base_tob = T_base_flange_final T_flange_cam T_cam_tob_desired`` with the TOB
frame parallel to the camera frame 550 mm along the camera Z axis.

Hand-eye transform of paradigm 1. The paper does not give it. With the optical axis along
the flange axis, the TOB would lie 13 degrees off axis at the initial state, outside the
16 mm lens's +-11 x +-8 degree field of view, whereas the paper's Fig. 14 shows it in both
views. :func:`paradigm1_hand_eye` therefore keeps the configuration's camera position on
the flange and tilts the camera (smallest rotation of its Z axis) so that the TOB is at the
image centre at the initial state; since the TOB's place depends on the camera mount
through the goal, this is solved as a fixed point (a few iterations).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from psvs_sim.control.dls import CameraTwistResolver
from psvs_sim.control.pbvs import pbvs_error, pbvs_twist_unchecked, saturate_twist
from psvs_sim.geometry import invert_pose, make_pose, pose_to_state, rotation_angle, skew, state_to_pose
from psvs_sim.sim.loop import ServoLoop, Timing
from psvs_sim.sim.sensing import DEFAULT_CENTROID_SIGMA_PX, FastSensor, ImageSensor
from psvs_sim.sim.world import build_world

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


def paradigm1_hand_eye(T_flange_cam: np.ndarray, max_iterations: int = 1000) -> np.ndarray:
    """The camera mount of paradigm 1 (see the module docstring)."""
    T0, T1 = state_to_pose(PAPER_INITIAL_STATE), state_to_pose(PAPER_FINAL_STATE)
    D = invert_pose(T0) @ T1
    t_fc = np.asarray(T_flange_cam, dtype=float)[:3, 3]
    ez = np.array([0.0, 0.0, 1.0])
    R = np.eye(3)
    for _ in range(max_iterations):
        p = (D @ make_pose(R, t_fc) @ T_CAM_TOB_DESIRED)[:3, 3]  # TOB origin, initial flange frame
        d = (p - t_fc) / np.linalg.norm(p - t_fc)
        v, c = np.cross(ez, d), float(ez @ d)
        R_next = np.eye(3) + skew(v) + skew(v) @ skew(v) / (1.0 + c)
        done = np.max(np.abs(R_next - R)) < 1e-14
        R = R_next
        if done:
            break
    return make_pose(R, t_fc)


def pose_errors(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Position (m) and orientation (rad) distance between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), rotation_angle(T_a[:3, :3].T @ T_b[:3, :3])


class PBVSController:
    """PBVS on the newest frame -> camera twist -> joint velocities; brakes when the TOB is lost."""

    def __init__(self, resolver: CameraTwistResolver, gain=DEFAULT_GAIN, T_cam_tob_desired=T_CAM_TOB_DESIRED,
                 twist_limits=TWIST_LIMITS):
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
class ServoSetup:
    """Everything a servo run needs, built once (world, kinematics, loop, controller)."""

    world: object
    kin: object
    loop: ServoLoop
    controller: PBVSController
    sensor: object
    q0: np.ndarray
    T_world_tob: np.ndarray
    T_world_flange_goal: np.ndarray
    initial_ik: object
    rng: np.random.Generator = field(repr=False)
    _figure_sensor: object = field(default=None, repr=False)

    def complex_image(self) -> np.ndarray:
        """The complex image of the current scene (rendered also in fast mode, for figures)."""
        if isinstance(self.sensor, ImageSensor):
            return self.sensor.render(self.world)
        if self._figure_sensor is None:
            # its own generator: rendering a figure must not change the run's noise draws
            self._figure_sensor = ImageSensor(self.world.config, self.world.target, np.random.default_rng(0))
        return self._figure_sensor.render(self.world)

    def close(self) -> None:
        self.sensor.close()
        if self._figure_sensor is not None:
            self._figure_sensor.close()


def paradigm1_tob_pose(config) -> np.ndarray:
    """Where paradigm 1 puts the TOB: the servo goal seen from the paper's final state,
    ``T_base_flange(final) @ T_flange_cam @ T_cam_tob_desired``, with the paradigm's hand-eye
    transform derived from ``config``."""
    T_flange_cam = paradigm1_hand_eye(config.T_flange_cam)
    return state_to_pose(PAPER_FINAL_STATE) @ T_flange_cam @ T_CAM_TOB_DESIRED


def paradigm1_setup(mode: str = "fast", noise: bool = True, timing: Timing | None = None, gain=DEFAULT_GAIN,
                    config=None, rgb_images: bool = False, track_peaks: bool = True, extras=None) -> ServoSetup:
    """Paradigm 1: world, arm at the paper's initial state (IK), TOB at the goal placement.

    ``extras(spec)`` adds task objects to the scene before it is compiled (see :func:`build_world`).
    """
    from psvs_sim.errors import InvalidInputError, UnreachableError
    from psvs_sim.optics.config import PSVSConfig
    from psvs_sim.robot import Kinematics, load_limits, solve_ik
    from psvs_sim.sensor.effects import SensorEffects
    from psvs_sim.targets import LedTarget

    if mode not in ("fast", "image"):
        raise InvalidInputError(f"mode must be 'image' or 'fast', got {mode!r}")
    base = PSVSConfig() if config is None else config
    config = base.replace(T_flange_cam=paradigm1_hand_eye(base.T_flange_cam))
    target = LedTarget()
    world = build_world("puma761", config, target, extras)
    kin = Kinematics("puma761")
    limits = load_limits("puma761")
    T_goal = state_to_pose(PAPER_FINAL_STATE)
    ik0 = solve_ik(kin, state_to_pose(PAPER_INITIAL_STATE))
    if not ik0.success:
        raise UnreachableError(f"the paper's initial state is out of reach of the PUMA 761: {ik0.message}")
    rng = np.random.default_rng(0)
    if mode == "fast":
        sensor = FastSensor(config, target, rng, sigma_px=DEFAULT_CENTROID_SIGMA_PX if noise else 0.0)
    else:
        sensor = ImageSensor(config, target, rng, effects=SensorEffects() if noise else SensorEffects.noiseless(),
                             rgb=rgb_images)
    loop = ServoLoop(world, limits, sensor, rng, timing, track_peaks=track_peaks)
    resolver = CameraTwistResolver(kin, config.T_flange_cam, limits.lower, limits.upper)
    T_world_tob = paradigm1_tob_pose(base)
    return ServoSetup(world, kin, loop, PBVSController(resolver, gain), sensor, ik0.q, T_world_tob, T_goal, ik0, rng)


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
    loop.reset(setup.q0, setup.T_world_tob, seed)
    initial_image = setup.complex_image() if images else None
    rows, inside_since = [], None
    n_cycles = int(round(duration_s / loop.timing.control_dt))
    lost_cycles, was_tracked = 0, True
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
        if progress and tracked != was_tracked:
            what = "found again, servoing" if tracked else f"lost ({loop.frame.result.status}), braking to rest"
            print(f"servo: t = {loop.time:6.2f} s, target {what}", file=sys.stderr)
        was_tracked = tracked
        row[LOG_COLUMNS.index("cam_vx_mm_s"):LOG_COLUMNS.index("cam_wz_deg_s") + 1] = list(
            np.concatenate([ctl.twist[:3] * 1e3, np.degrees(ctl.twist[3:])]))
        loop.run_cycle()
        if progress and loop.cycle % 50 == 0:
            print(f"servo: t = {loop.time:6.2f} s, position error {pos_err:8.3f} mm, orientation error "
                  f"{rot_err:7.3f} deg, status {loop.frame.result.status}", file=sys.stderr)
    wall = time.perf_counter() - t_wall
    final_image = setup.complex_image() if images else None
    pos_err, rot_err = pose_errors(world.T_world_flange(), setup.T_world_flange_goal)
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
        "goal_state": list(PAPER_FINAL_STATE),
        "initial_state": [float(x) for x in pose_to_state(setup.kin.forward(setup.q0))],
        "paper_initial_state": list(PAPER_INITIAL_STATE),
        "initial_ik_position_error_mm": float(setup.initial_ik.position_error_m * 1e3),
        "initial_ik_orientation_error_deg": float(np.degrees(setup.initial_ik.orientation_error_rad)),
        "max_joint_velocity_ratio": float(loop.peak_velocity_ratio),
        "max_joint_acceleration_ratio": float(loop.peak_acceleration_ratio),
        "lost_cycles": int(lost_cycles),
        "frames_processed": int(loop.frames_processed),
        "tolerance_mm": tol_mm,
        "tolerance_deg": tol_deg,
        "mode": loop.sensor.mode,
        "timing": loop.timing.to_dict(),
        "T_flange_cam": world.config.T_flange_cam.tolist(),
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
    pos_err, rot_err = pose_errors(world.T_world_flange(), setup.T_world_flange_goal)
    return (
        [loop.cycle, loop.time, res.status, loop.frame.index, loop.frame_age_s]
        + list(pose_to_state(T_wf))
        + list(tw[:3] * 1e3) + list(np.degrees(tw[3:]))
        + est
        + [pos_err * 1e3, float(np.degrees(rot_err))]
        + [0.0] * 6
        + list(q) + list(qd)
    )
