"""A scenario made runnable: world, kinematics, sensor, loop and disturbance hooks, built once
and checked before anything runs (:func:`build_session`).

Belief against truth: the world (rendering, the exact LED projection, the reward's errors) uses
the scenario's true PSVS and hand-eye transform; perception gets the believed PSVS and the
controller's resolver the believed hand-eye transform (:meth:`Scenario.belief_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from psvs_sim.control.dls import CameraTwistResolver, manipulability
from psvs_sim.errors import ConfigError, UnreachableError
from psvs_sim.geometry import invert_pose, make_pose, rotation_from_theta_u, state_to_pose
from psvs_sim.optics.projection import project_pinhole
from psvs_sim.robot import Kinematics, load_limits, solve_ik
from psvs_sim.scenario import Scenario
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sim.disturbances import MovingTarget, Occlusions, motion_of
from psvs_sim.sim.loop import ServoLoop
from psvs_sim.sim.sensing import FastSensor, ImageSensor
from psvs_sim.sim.world import build_world

#: Draws of a random start before giving up (each one an IK solve).
MAX_START_DRAWS = 1000


@dataclass
class Session:
    """Everything a run of a scenario needs (see the module docstring)."""

    scenario: Scenario
    world: object  # psvs_sim.sim.world.World, with the true PSVS
    kin: Kinematics
    limits: object
    loop: ServoLoop
    sensor: object
    resolver: CameraTwistResolver  # the believed hand-eye transform
    true_config: object
    belief_config: object
    T_world_tob: np.ndarray  # the TOB's placement
    T_world_flange_goal: np.ndarray
    T_cam_tob_desired: np.ndarray
    q0: np.ndarray | None  # the start's joint angles (None for a random start)
    initial_ik: object
    q_goal: np.ndarray
    rng: np.random.Generator = field(repr=False)
    _figure_sensor: object = field(default=None, repr=False)

    def start_q(self, rng: np.random.Generator) -> np.ndarray:
        """Joint angles of a start: the scenario's fixed start, or a draw from ``rng``."""
        return self.q0 if self.q0 is not None else self.random_start(rng)

    def random_start(self, rng: np.random.Generator) -> np.ndarray:
        """The camera displaced from its goal pose by a translation uniform in
        +-``translation_mm`` and a rotation with each theta*u component uniform in
        +-``rotation_deg``, redrawn until the IK succeeds with every joint ``joint_margin_rad``
        inside its limits, the camera Jacobian's manipulability is at least
        ``min_manipulability`` and the three LEDs are inside both views with ``view_margin_px``."""
        st, cfg = self.scenario.start, self.true_config
        T_world_cam_goal = self.T_world_flange_goal @ cfg.T_flange_cam
        trans, rot = np.asarray(st.translation_mm) / 1e3, np.radians(st.rotation_deg)
        leds, margin = self.world.target.led_positions(), st.view_margin_px
        for _ in range(MAX_START_DRAWS):
            dt = rng.uniform(-1.0, 1.0, 3) * trans
            dr = rng.uniform(-1.0, 1.0, 3) * rot
            T_cam = T_world_cam_goal @ make_pose(rotation_from_theta_u(dr), dt)
            T_cam_tob = invert_pose(T_cam) @ self.T_world_tob
            proj = project_pinhole(cfg, leds @ T_cam_tob[:3, :3].T + T_cam_tob[:3, 3])
            uv = proj.uv
            inside = (np.all(proj.visible) and np.all(uv[..., 0] > margin)
                      and np.all(uv[..., 0] < cfg.width_px - 1 - margin)
                      and np.all(uv[..., 1] > margin) and np.all(uv[..., 1] < cfg.height_px - 1 - margin))
            if not inside:
                continue
            ik = solve_ik(self.kin, T_cam @ invert_pose(cfg.T_flange_cam), q0=self.q_goal, restarts=0)
            if not (ik.success and np.all(self.limits.margin(ik.q) > st.joint_margin_rad)):
                continue
            if manipulability(self.resolver.camera_pose_and_jacobian(ik.q)[1]) >= st.min_manipulability:
                return ik.q
        raise UnreachableError(f"scenario {self.scenario.name!r}: no random start with the TOB in both views "
                               f"was found in {MAX_START_DRAWS} draws (scenario.start is too wide or too strict)")

    def reset(self, q0, seed: int) -> None:
        """The arm at rest at ``q0``, the TOB at its placement, time 0, generators seeded."""
        self.loop.reset(q0, self.T_world_tob, seed)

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


def build_session(scenario: Scenario, *, extras=None, motion=None, hooks=(), track_peaks: bool = True,
                  rgb_images: bool = False, session_class=Session, **fields) -> Session:
    """Build and check the world of ``scenario`` (errors name the field before anything runs).

    ``extras(spec)`` adds task objects to the scene before it is compiled; ``motion`` (an
    object with ``reset(seed)`` and ``pose(t)``) moves the TOB instead of the scenario's
    ``target_motion`` (the teach layer's operator); ``hooks`` are the task's own loop hooks,
    run after the scenario's; ``fields`` go to ``session_class``.
    """
    true, belief = scenario.true_config(), scenario.belief_config()
    T_cam_tob_desired = scenario.T_cam_tob_desired
    _check_view_at_goal(scenario, true)
    kin, limits = Kinematics(scenario.robot), load_limits(scenario.robot)
    q0, initial_ik = _fixed_start(scenario, kin, limits)
    T_goal = scenario.T_world_flange_goal
    goal_ik = solve_ik(kin, T_goal, q0=q0) if q0 is not None else solve_ik(kin, T_goal)
    if not goal_ik.success:
        raise UnreachableError(f"scenario.goal.flange_state_mm_deg {list(scenario.goal_flange_state_mm_deg)} is out "
                               f"of reach of the {scenario.robot}: {goal_ik.message}")
    if scenario.start.kind == "goal":
        q0, initial_ik = goal_ik.q, goal_ik
    T_world_tob = scenario.T_world_tob(true)
    sensor_spec, dist = scenario.sensor, scenario.disturbances
    if sensor_spec.mode == "image" and any(o.view != "both" for o in dist.occlusions):
        raise ConfigError("scenario.disturbances.occlusions: the rendered sensor hides an LED from both views only "
                          "(view 'both'); one view alone needs sensor.mode 'fast'")
    if motion is None and dist.target_motion.kind == "operator":
        raise ConfigError("scenario.disturbances.target_motion 'operator' is the teach layer's (psvs-sim teach, "
                          "psvs_sim/Track-v1)")
    motion = motion if motion is not None else motion_of(dist.target_motion, T_world_tob)
    world = build_world(scenario.robot, true, scenario.target, extras)
    rng = np.random.default_rng(0)
    if sensor_spec.mode == "fast":
        sensor = FastSensor(true, scenario.target, rng, sigma_px=sensor_spec.centroid_sigma_px if sensor_spec.noise
                            else 0.0, belief=belief)
    else:
        sensor = ImageSensor(true, scenario.target, rng, rgb=rgb_images, belief=belief,
                             effects=SensorEffects() if sensor_spec.noise else SensorEffects.noiseless())
    world_hooks = []
    if motion is not None:
        world_hooks.append(MovingTarget(motion))
    if dist.occlusions:
        world_hooks.append(Occlusions(dist.occlusions))
    loop = ServoLoop(world, limits, sensor, rng, scenario.timing, track_peaks=track_peaks,
                     hooks=(*world_hooks, *hooks),
                     frame_dropout_probability=dist.frame_dropout_probability)
    resolver = CameraTwistResolver(kin, belief.T_flange_cam, limits.lower, limits.upper)
    return session_class(scenario=scenario, world=world, kin=kin, limits=limits, loop=loop, sensor=sensor,
                         resolver=resolver, true_config=true, belief_config=belief, T_world_tob=T_world_tob,
                         T_world_flange_goal=T_goal, T_cam_tob_desired=T_cam_tob_desired, q0=q0,
                         initial_ik=initial_ik, q_goal=goal_ik.q, rng=rng, **fields)


def _fixed_start(scenario: Scenario, kin, limits):
    """(q0, IK result) of a state or joints start; (None, None) otherwise."""
    st = scenario.start
    if st.kind == "state":
        ik = solve_ik(kin, state_to_pose(st.flange_state_mm_deg))
        if not ik.success:
            raise UnreachableError(f"scenario.start.flange_state_mm_deg {list(st.flange_state_mm_deg)} is out of "
                                   f"reach of the {scenario.robot}: {ik.message}")
        return ik.q, ik
    if st.kind == "joints":
        q = np.asarray(st.q_rad, dtype=float)
        if not limits.contains(q):
            raise ConfigError(f"scenario.start.q_rad {list(st.q_rad)} is outside the {scenario.robot}'s joint limits")
        return q, None
    return None, None


def _check_view_at_goal(scenario: Scenario, true) -> None:
    """Both views must see the three LEDs at the goal, or no controller can get there."""
    T = scenario.T_cam_tob_desired
    leds = scenario.target.led_positions() @ T[:3, :3].T + T[:3, 3]
    if np.any(leds[:, 2] <= 0):
        raise ConfigError("scenario.goal.T_cam_tob_mm_deg puts the target behind the camera")
    proj = project_pinhole(true, leds)
    if not np.all(proj.visible):
        view, led = np.argwhere(~proj.visible)[0]
        raise ConfigError(f"scenario.goal.T_cam_tob_mm_deg: the PSVS cannot see the target at the goal (LED {led} "
                          f"is outside the {('left', 'right')[view]} view)")
