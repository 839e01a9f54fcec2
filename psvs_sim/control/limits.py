"""Ruckig velocity-interface streaming limiter: jerk-limited joint motion, one cycle at a time.

Every cycle the controller asks for a joint velocity; :class:`JointLimiter` moves the joint
reference (position, velocity, acceleration) one ``dt`` toward it with Ruckig's velocity
control interface, so the reference never exceeds the acceleration and jerk limits. The
velocity interface neither enforces ``max_velocity`` nor (in the free edition) position
limits, so the limiter does both itself before Ruckig sees the target:

* the velocity target is clamped to ``+-velocity`` (Ruckig then reaches it without
  overshoot, so the reference velocity stays within the limit);
* near a position limit the target is clamped to the largest speed from which the joint can
  still brake to rest, jerk-limited, before the limit (braking distance
  ``d(v) = v^2 / (2 a) + v a / (2 j)``), minus the travel while the target holds; and a
  joint that could reach its limit within one hold is re-checked every step: once its
  present motion (acceleration included) could no longer stop in time, its target becomes
  zero and it brakes on its own, time-optimally (not synchronised with the others). The
  reference never leaves the position limits, and never jumps to stay inside them.

Non-finite targets (NaN, inf) never reach Ruckig or the actuators: such a target is replaced
by zero velocity (the arm brakes within its limits) and ``JointLimiter.last_nonfinite`` is
set. :meth:`JointLimiter.stop` brakes to rest the same way (lost target). Ruckig's waypoint
feature (``intermediate_positions``) is never used: the free edition sends it to a remote
service.

Streaming without a per-step ``Ruckig.update``: ``update`` recalculates only when its input
differs from the last one (the state it reached included) and otherwise samples the same
trajectory at ``time += dt``. The limiter does the same itself: it calculates the
trajectory (``Ruckig.calculate``) when the target, the synchronisation or the state was
changed from outside, and samples it with ``Trajectory.at_time`` at the same accumulated
times, so the reference is bitwise the one of per-step ``update`` calls (tested), without
writing the state back into Ruckig's input every physics step.
"""

from __future__ import annotations

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import njit
from psvs_sim.validation import finite_vector, positive


def _stopping_distance(v: np.ndarray, acc: np.ndarray, a_max: np.ndarray, j_max: np.ndarray) -> np.ndarray:
    """Upper bound of the distance travelled in +direction before rest, jerk-limited.

    Ramping the acceleration from ``acc`` to ``-a_max`` takes ``(acc+ + a_max) / j`` and can
    raise the speed by at most ``acc+^2 / (2 j)``; braking from that peak takes at most
    ``v_peak / a_max``. Zero for a joint not moving in +direction.
    """
    a_pos = np.maximum(acc, 0.0)
    v_peak = np.maximum(v, 0.0) + a_pos * a_pos / (2.0 * j_max)
    d = v_peak * (a_pos + a_max) / j_max + v_peak * v_peak / (2.0 * a_max)
    return np.where((v > 0.0) | (acc > 0.0), d, 0.0)


@njit
def _clamp_target(t, q, lower, upper, v_max, a_max, j_max, margin, guard_distance):
    """:meth:`JointLimiter.set_target`'s clamps of the velocity target ``t`` (a copy of the
    caller's, written in place), per joint: a non-finite target anywhere brakes every joint
    (zero; flagged); then ``+-v_max``; then the brake-before-the-limit bound, the speed from
    which a joint at zero acceleration still stops, jerk-limited, within the room to the
    limit less ``margin`` (the travel at full speed while this target holds):
    ``d(v) = v^2 / (2 a) + v c / a`` with ``c = a^2 / (2 j)`` solves to
    ``v = sqrt(c^2 + 2 a room) - c``. Returns ``(t, nonfinite, guarded)``; ``guarded``: some
    joint's room is within ``guard_distance`` (re-checked every step, see ``_guard_limits``)."""
    n = t.size
    nonfinite = False
    for k in range(n):
        if not np.isfinite(t[k]):
            nonfinite = True
    guarded = False
    for k in range(n):
        v = 0.0 if nonfinite else min(max(t[k], -v_max[k]), v_max[k])
        c = a_max[k] * a_max[k] / (2.0 * j_max[k])
        room_up = max(upper[k] - q[k] - margin[k], 0.0)
        room_down = max(q[k] - lower[k] - margin[k], 0.0)
        v = min(v, np.sqrt(c * c + 2.0 * a_max[k] * room_up) - c)
        t[k] = max(v, c - np.sqrt(c * c + 2.0 * a_max[k] * room_down))
        guarded = guarded or room_up <= guard_distance[k] or room_down <= guard_distance[k]
    return t, nonfinite, guarded


class JointLimiter:
    """Jerk-limited joint reference for ``n`` joints (SI: rad, rad/s, rad/s^2, rad/s^3).

    ``lower``/``upper``/``velocity``/``acceleration``/``jerk`` are per-joint limits; ``scale``
    (0, 1] shrinks velocity and acceleration so that the real arm, which tracks the reference
    with a small lag, stays within the true limits. ``hold_time`` is how long one target is
    held (the control period; default ``dt``): the position-limit margin covers that travel.
    """

    def __init__(self, lower, upper, velocity, acceleration, jerk, dt: float, scale: float = 1.0,
                 hold_time: float | None = None):
        self.lower = finite_vector(lower, "joint lower limits")
        n = self.lower.size
        self.upper = finite_vector(upper, "joint upper limits", n)
        if np.any(self.upper <= self.lower):
            raise InvalidInputError("joint upper limits must exceed the lower limits")
        scale = positive(scale, "limit scale")
        if scale > 1.0:
            raise InvalidInputError(f"limit scale must lie in (0, 1], got {scale}")
        self.v_max = finite_vector(velocity, "joint velocity limits", n) * scale
        self.a_max = finite_vector(acceleration, "joint acceleration limits", n) * scale
        self.j_max = finite_vector(jerk, "joint jerk limits", n)
        for name, arr in (("velocity", self.v_max), ("acceleration", self.a_max), ("jerk", self.j_max)):
            if np.any(arr <= 0):
                raise InvalidInputError(f"joint {name} limits must be > 0")
        self.dt = positive(dt, "limiter cycle dt")
        self.hold_time = self.dt if hold_time is None else positive(hold_time, "limiter hold_time")
        self.n = n
        self._otg = Ruckig(n, self.dt)
        self._inp = InputParameter(n)
        self._traj = Trajectory(n)
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.max_velocity = self.v_max.tolist()
        self._inp.max_acceleration = self.a_max.tolist()
        self._inp.max_jerk = self.j_max.tolist()
        self._inp.target_acceleration = [0.0] * n
        self._target = np.zeros(n)
        self.last_nonfinite = False
        self._guarded = False
        v, a, j = self.v_max, self.a_max, self.j_max
        self._margin = v * (self.hold_time + self.dt)
        self._guard_distance = _stopping_distance(v, a, a, j) + self._margin
        self._step_margin2 = np.tile(v * self.dt, 2)
        self._a_max2, self._j_max2 = np.tile(a, 2), np.tile(j, 2)
        # Horizons the guard's proof tries at once (steps): 1, 2, 4, .., 32 holds. The longest
        # proven one counts; far from the limits a check then runs about once a second.
        hold_steps = max(1, int(round(self.hold_time / self.dt)))
        self._proof_horizon_steps = hold_steps * 2 ** np.arange(6)[:, None]
        self._clear_steps = 0
        self.reset(0.5 * (self.lower + self.upper))

    @classmethod
    def from_limits(cls, limits, dt: float, scale: float = 1.0, hold_time: float | None = None) -> "JointLimiter":
        """From a ``JointLimits``-like object (``lower, upper, velocity, acceleration, jerk``)."""
        return cls(limits.lower, limits.upper, limits.velocity, limits.acceleration, limits.jerk, dt, scale, hold_time)

    def reset(self, q, qd=None, qdd=None) -> None:
        """Restart from joint positions ``q`` (inside the limits), velocity and acceleration."""
        q = finite_vector(q, "joint positions", self.n)
        if np.any(q < self.lower) or np.any(q > self.upper):
            raise InvalidInputError("joint positions must lie within the joint limits")
        zero = np.zeros(self.n)
        qd = zero if qd is None else finite_vector(qd, "joint velocities", self.n)
        qdd = zero if qdd is None else finite_vector(qdd, "joint accelerations", self.n)
        # The reference state (plain lists, as Ruckig returns them); written into Ruckig's
        # input only when a new trajectory is calculated.
        self._p, self._v, self._a = q.tolist(), qd.tolist(), qdd.tolist()
        self._traj_input, self._time = None, 0.0  # (target, synchronisation) of the trajectory
        self._set_velocity_target(zero, None)
        self.last_nonfinite = False
        self._guarded = False
        self._clear_steps = 0

    def set_target(self, qd_target) -> np.ndarray:
        """Set the velocity target for the next cycles; returns the clamped target actually used.

        Wrong length is an error; non-finite entries make the whole target zero (brake) and
        set ``last_nonfinite``.
        """
        t = np.asarray(qd_target, dtype=np.float64)
        if t.shape != (self.n,):
            raise InvalidInputError(f"joint velocity target must have shape ({self.n},), got {t.shape}")
        t, self.last_nonfinite, self._guarded = _clamp_target(
            np.array(t), np.array(self._p), self.lower, self.upper, self.v_max, self.a_max, self.j_max,
            self._margin, self._guard_distance)
        self._set_velocity_target(t, None)
        self._guard_limits()
        return self._target

    def _set_velocity_target(self, t: np.ndarray, sync) -> None:
        """The target and per-joint synchronisation of the next steps. As ``Ruckig.update``
        does, the next step calculates a new trajectory only if they differ from those of the
        present one (not, e.g., when the guard brakes again exactly as before)."""
        self._target, self._sync, self._target_list = t, sync, t.tolist()
        self._recalculate = self._traj_input != (self._target_list, sync)

    def stop(self) -> None:
        """Brake to rest within the acceleration and jerk limits (e.g. the target was lost)."""
        self.set_target(np.zeros(self.n))

    def _guard_limits(self) -> None:
        """Full brake (target 0) for a joint whose present motion, acceleration included, could
        not otherwise stop before its limit (one step of travel as the margin)."""
        if not self._guarded:
            self._clear_steps = 0
            return
        if self._clear_steps > 0:  # proven not to brake anything for these steps
            self._clear_steps -= 1
            return
        # Both directions in one pass over (2n,) arrays: [+direction; -direction].
        q, v, acc = np.array((self._p, self._v, self._a))
        room = np.concatenate((self.upper - q, q - self.lower)) - self._step_margin2
        v2, acc2 = np.concatenate((v, -v)), np.concatenate((acc, -acc))
        hit = _stopping_distance(v2, acc2, self._a_max2, self._j_max2) >= room
        if not hit.any():
            self._clear_steps = self._prove_clear(v2, acc2, room)
            return
        n = self.n
        t = self._target
        t = np.where(hit[:n], np.minimum(t, 0.0), t)
        t = np.where(hit[n:], np.maximum(t, 0.0), t)
        # A flagged joint brakes even when its target already points away from the limit: a
        # time-synchronised profile could still approach the limit too slowly to stop.
        braking = (t != self._target) | hit[:n] | hit[n:]
        if braking.any():
            # A braking joint must stop as fast as it can, not stretched to the others' timing.
            self._set_velocity_target(t, [Synchronization.No if b else Synchronization.Time for b in braking])

    def _prove_clear(self, v2: np.ndarray, acc2: np.ndarray, room: np.ndarray) -> int:
        """How many of the next steps' guard checks are sure to find nothing: 0 or the steps of
        the longest horizon ``H`` proven clear. Over ``H``, whatever the targets, the jerk limit
        bounds the acceleration by ``|acc| + j H``, the speed by ``|v| + (|acc| + j H) H`` and
        the travel by that speed times ``H``; the stopping distance grows with speed and
        acceleration, so if even those bounds stop before the room left after that travel, no
        check within ``H`` can brake (the checks are skipped: they would change nothing). The
        bounds grow with ``H``: the proven horizons are the shortest ones."""
        H = self._proof_horizon_steps * self.dt  # (K, 1)
        A = np.abs(acc2) + self._j_max2 * H
        V = np.abs(v2) + A * H
        proven = int((_stopping_distance(V, A, self._a_max2, self._j_max2) < room - V * H).all(axis=1).sum())
        # this step's check is the first of the horizon's
        return int(self._proof_horizon_steps[proven - 1, 0]) - 1 if proven else 0

    def step(self) -> list[float]:
        """Advance the reference by ``dt`` toward the current target; returns the new position.

        A plain list (the per-physics-step path: no array allocations); the braking bound of
        :meth:`set_target` keeps it inside the position limits.
        """
        if self._guarded:
            if self._clear_steps > 0:  # as _guard_limits would (no call per physics step)
                self._clear_steps -= 1
            else:
                self._guard_limits()
        if self._recalculate:
            inp = self._inp
            inp.current_position, inp.current_velocity, inp.current_acceleration = self._p, self._v, self._a
            inp.target_velocity, inp.per_dof_synchronization = self._target_list, self._sync
            res = self._otg.calculate(inp, self._traj)
            if res not in (Result.Working, Result.Finished):
                raise RuntimeError(f"Ruckig failed ({res}) from state q={self.q}, qd={self.qd}, qdd={self.qdd}")
            self._traj_input, self._recalculate, self._time = (self._target_list, self._sync), False, 0.0
        self._time += self.dt  # accumulated as Ruckig.update does (bitwise the same samples)
        self._p, self._v, self._a = self._traj.at_time(self._time)
        return self._p

    @property
    def q(self) -> np.ndarray:
        """Reference joint positions (rad)."""
        return np.array(self._p)

    @property
    def qd(self) -> np.ndarray:
        """Reference joint velocities (rad/s)."""
        return np.array(self._v)

    @property
    def qdd(self) -> np.ndarray:
        """Reference joint accelerations (rad/s^2)."""
        return np.array(self._a)

    @property
    def at_rest(self) -> bool:
        return bool(np.all(np.abs(self.qd) < 1e-9) and np.all(np.abs(self.qdd) < 1e-9))
