"""The multi-rate robot-in-the-loop cycle: physics, camera frames with latency, control.

Rates (all parameters of :class:`Timing`, defaulting to the paper's): physics steps of
``physics_dt`` (2 ms); camera exposures at ``camera_rate_hz`` (60 Hz), exposure ``k`` at
``t_k = k / camera_rate_hz``; frame ``k`` becomes available to the controller at
``t_k + latency_s`` (readout and processing); a control cycle every ``control_dt`` (28 ms)
acts on the newest available frame. Within a cycle the joint reference advances every
physics step through the Ruckig limiter (:class:`psvs_sim.control.limits.JointLimiter`)
and feeds the position actuators.

Exposure sampling: an exposure instant falls between physics steps; the scene is taken at
the first physics instant at or after it (at most ``physics_dt`` later). A frame that no
control cycle will ever read (a newer one becomes available before the next cycle) is not
processed at all: the controller sees exactly the frames it would see otherwise (only the
noise draws of the unread frames are not made), and rendering is the expensive part.

At :meth:`ServoLoop.reset` the camera is taken to have been running with the arm at rest, so
the frame of the initial scene is available at once.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from psvs_sim.control.limits import JointLimiter
from psvs_sim.jit import kernel_input, njit
from psvs_sim.scenario.timing import Timing
from psvs_sim.validation import in_range

_EPS = 1e-9


@dataclass
class Frame:
    """A processed camera frame: its exposure time, when it is available, and what it showed."""

    index: int
    exposure_s: float
    available_s: float
    result: object  # psvs_sim.perception.PerceptionResult (or a sensor's equivalent)
    image: np.ndarray | None = None  # the complex image, for sensors that render one


class ServoLoop:
    """One simulated arm + PSVS + TOB, stepped one control cycle at a time.

    ``sensor.measure(world)`` turns the current simulated scene into a perception result
    (rendered image or fast path, see :mod:`psvs_sim.sim.sensing`); ``sensor=None`` is a loop
    without a camera (no exposures, ``frame`` stays None). The caller sets a joint velocity
    target each cycle (:meth:`command`) or brakes (:meth:`stop`), then calls
    :meth:`run_cycle`. ``limiter`` is what turns commands into the actuators' reference every
    physics step (default: the Ruckig velocity-interface
    :class:`~psvs_sim.control.limits.JointLimiter`; replay streams positions instead).

    Hooks extend the cycle without changing it: each object of ``hooks`` may define
    ``reset(loop, seed)``, ``before_exposure(loop)`` (the scene at the exposure instant, before
    the sensor measures: a moving target goes there), ``after_exposure(loop, frame)`` and
    ``after_cycle(loop)``.

    Disturbances of the camera stream, drawn from their own generator (seeded at
    :meth:`reset`, so that the sensor noise draws are those of an undisturbed run): each frame
    is lost with probability ``frame_dropout_probability``, and arrives
    ``Timing.latency_jitter_s`` x U(0, 1) later than its latency. The controller always reads
    the newest exposure that has arrived.
    """

    def __init__(self, world, limits, sensor, rng: np.random.Generator, timing: Timing | None = None,
                 limit_scale: float = 0.95, track_peaks: bool = True, limiter=None, hooks=(),
                 frame_dropout_probability: float = 0.0):
        self.world = world
        self.timing = Timing() if timing is None else timing
        world.model.opt.timestep = self.timing.physics_dt
        self.limits = limits
        self.sensor = sensor
        self.limiter = limiter if limiter is not None else JointLimiter.from_limits(
            limits, self.timing.physics_dt, scale=limit_scale, hold_time=self.timing.control_dt)
        self.track_peaks = track_peaks
        self.hooks = tuple(hooks)
        self._before_exposure = [h.before_exposure for h in self.hooks if hasattr(h, "before_exposure")]
        self._after_exposure = [h.after_exposure for h in self.hooks if hasattr(h, "after_exposure")]
        self._after_cycle = [h.after_cycle for h in self.hooks if hasattr(h, "after_cycle")]
        # a probability against a uniform draw in [0, 1) per frame (_extra_latency); outside
        # [0, 1] it would pass for another one (0 or 1) and consume draws differently
        self.dropout = in_range(frame_dropout_probability, "frame_dropout_probability", 0.0, 1.0)
        self._disturbed = self.dropout > 0.0 or self.timing.latency_jitter_s > 0.0
        self._v_lim = kernel_input(limits.velocity)
        self._a_lim = kernel_input(limits.acceleration)
        # all of MuJoCo's velocities before a cycle (row 0) and after each of its physics steps
        # (whole rows: a plain copy per step; the arm's columns are picked once per cycle)
        self._qvel = np.zeros((self.timing.substeps + 1, world.model.nv))
        self._dof = kernel_input(world.dof_adr, np.int64)
        self.rng = rng  # shared with the sensor; reseeded in place by reset()
        self.disturbance_rng = np.random.default_rng(0)
        self.reset_counters()

    def reset_counters(self) -> None:
        self.time = 0.0
        self.step_count = 0
        self.cycle = 0
        self.frames_processed = 0
        self.frames_dropped = 0
        self.peak_velocity_ratio = 0.0
        self.peak_acceleration_ratio = 0.0
        self._pending: deque[Frame] = deque()
        self._fates: dict[int, float] = {}  # frame -> extra latency (s), inf if lost
        self._next_exposure = 1
        self._next_exposure_s = self._exposure_s(1) if self.sensor is not None else math.inf
        self.frame: Frame | None = None

    def reset(self, q0, T_world_tob, seed: int) -> None:
        """Arm at rest at ``q0``, TOB at ``T_world_tob``, time 0, the initial frame available."""
        self.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        self.disturbance_rng = np.random.default_rng([seed, 1])
        if self.sensor is not None and hasattr(self.sensor, "reset"):
            self.sensor.reset()
        self.world.set_tob_pose(T_world_tob)
        self.world.set_joint_state(q0)
        self.limiter.reset(q0)
        self.reset_counters()
        for hook in self.hooks:
            if hasattr(hook, "reset"):
                hook.reset(self, seed)
        if self.sensor is not None:
            self.frame = self._measure(0, 0.0, 0.0)
            self.frames_processed = 1
        self._qvel[0] = 0.0

    def command(self, qd_target) -> np.ndarray:
        """Joint velocity target for the next cycle (clamped; non-finite -> brake, flagged)."""
        return self.limiter.set_target(qd_target)

    def stop(self) -> None:
        self.limiter.stop()

    def _measure(self, k: int, exposure_s: float, available_s: float) -> Frame:
        for hook in self._before_exposure:
            hook(self)
        if self._before_exposure:
            mujoco.mj_kinematics(self.world.model, self.world.data)
        result = self.sensor.measure(self.world)
        frame = Frame(k, exposure_s, available_s, result, getattr(self.sensor, "last_image", None))
        for hook in self._after_exposure:
            hook(self, frame)
        return frame

    def _extra_latency(self, k: int) -> float:
        """Frame ``k``'s delay beyond ``latency_s`` (inf: lost), drawn once per frame, in frame order."""
        fates = self._fates
        while len(fates) < k:
            j = len(fates) + 1
            lost = self.dropout > 0.0 and self.disturbance_rng.random() < self.dropout
            jitter = self.timing.latency_jitter_s * self.disturbance_rng.random() if self.timing.latency_jitter_s else 0.0
            fates[j] = math.inf if lost else jitter
        return fates[k]

    def _available_s(self, k: int) -> float:
        t = self.timing
        base = k / t.camera_rate_hz + t.latency_s
        return base + self._extra_latency(k) if self._disturbed else base

    def _frame_needed(self, k: int) -> bool:
        """Whether some control cycle will read frame ``k`` (none does when a newer frame has
        arrived by the first cycle after it)."""
        t = self.timing
        avail = self._available_s(k)
        if avail == math.inf:
            return False
        first_cycle = math.ceil(avail / t.control_dt - _EPS) * t.control_dt
        j = k + 1
        while j / t.camera_rate_hz + t.latency_s <= first_cycle + _EPS:
            if self._available_s(j) <= first_cycle + _EPS:
                return False
            j += 1
        return True

    def _exposure_s(self, k: int) -> float:
        """When exposure ``k`` counts as due (``_EPS`` early, against rounding of the step times)."""
        return k / self.timing.camera_rate_hz - _EPS

    def _expose_due_frames(self) -> None:
        t = self.timing
        while self._next_exposure_s <= self.time:
            k = self._next_exposure
            self._next_exposure += 1
            self._next_exposure_s = self._exposure_s(k + 1)
            if self._disturbed and self._available_s(k) == math.inf:
                self.frames_dropped += 1
            if self._frame_needed(k):
                # mj_step leaves xpos/cam_xpos at the pre-step state: bring them to now.
                mujoco.mj_kinematics(self.world.model, self.world.data)
                ex = k / t.camera_rate_hz
                self._pending.append(self._measure(k, ex, self._available_s(k)))
                self.frames_processed += 1

    def _deliver_frames(self) -> None:
        # The pending frames arrive in exposure order, whatever their jitter: a frame overtaken
        # by a newer one is not needed (_frame_needed), so it was never processed.
        pending, now = self._pending, self.time + _EPS
        while pending and pending[0].available_s <= now:
            self.frame = pending.popleft()

    def run_cycle(self) -> None:
        """Advance one control period: physics substeps, exposures, frames that became available.

        ``time`` and ``step_count`` are the exposure's while the sensor measures, and the end
        of the cycle's afterwards."""
        m, d = self.world.model, self.world.data
        dt, n0 = self.timing.physics_dt, self.step_count
        ctrl, step, qvel, qvel_now = d.ctrl, self.limiter.step, self._qvel, d.qvel
        track, mj_step = self.track_peaks, mujoco.mj_step
        for i in range(1, self.timing.substeps + 1):
            ctrl[:] = step()
            mj_step(m, d)
            if track:
                qvel[i] = qvel_now
            if self._next_exposure_s <= (n0 + i) * dt:
                self.step_count = n0 + i
                self.time = self.step_count * dt
                self._expose_due_frames()
        self.step_count = n0 + self.timing.substeps
        self.time = self.step_count * dt
        mujoco.mj_kinematics(m, d)
        self.cycle += 1
        if track:
            self._track_peaks()
        self._deliver_frames()
        for hook in self._after_cycle:
            hook(self)

    def _track_peaks(self) -> None:
        """Peak |qd| and |qdd| (finite differences over one physics step) over the last cycle's
        physics steps, as ratios of the limits."""
        v, a = _peak_ratios(self._qvel, self._dof, self.timing.physics_dt, self._v_lim, self._a_lim)
        self.peak_velocity_ratio = max(self.peak_velocity_ratio, v)
        self.peak_acceleration_ratio = max(self.peak_acceleration_ratio, a)
        self._qvel[0] = self._qvel[-1]

    @property
    def frame_age_s(self) -> float:
        """How old the newest available frame's exposure is."""
        return self.time - self.frame.exposure_s


@njit
def _peak_ratios(qvel, dof, dt, v_lim, a_lim):
    """Largest ``|qd| / v_lim`` over rows 1.. of ``qvel`` and ``|qd_i - qd_(i-1)| / (dt a_lim)``
    over consecutive rows, for the columns ``dof`` (joint ``k`` is column ``dof[k]``)."""
    v_peak = a_peak = 0.0
    for i in range(1, qvel.shape[0]):
        for k in range(dof.size):
            c = dof[k]
            v_peak = max(v_peak, abs(qvel[i, c]) / v_lim[k])
            a_peak = max(a_peak, abs(qvel[i, c] - qvel[i - 1, c]) / (dt * a_lim[k]))
    return v_peak, a_peak
