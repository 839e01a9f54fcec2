"""Ruckig position-interface streaming of a joint reference to the MuJoCo arm's position
actuators, with an inverse-dynamics feed-forward: the replay's reference generator
(:mod:`psvs_sim.teach.replay`)."""

from __future__ import annotations

import mujoco
import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

class PositionStreamer:
    """Ruckig position-interface streaming, a drop-in for the loop's velocity limiter.

    :meth:`set_target` (once per cycle) computes the jerk-limited trajectory from the current
    reference state to the target state (position, velocity, acceleration) with
    ``minimum_duration = cycle_s``: when the target is within the limits the reference reaches
    it exactly at the end of the cycle, otherwise later (the limits always win). Ruckig's
    waypoints (``intermediate_positions``) are never used. :meth:`step` (every physics step)
    advances along that trajectory and returns the actuator command.

    Feed-forward: a position actuator applies ``gain * ctrl + b0 + b1 q + b2 qd``; the command
    is the ``ctrl`` for which that force equals the inverse dynamics of the reference
    (``mj_inverse`` at the reference position, velocity and acceleration: inertia, armature,
    Coriolis, joint damping), evaluated at the reference state, so the servo's own stiffness only has
    to correct deviations. With ``feedforward=False`` the command is the reference position.
    """

    def __init__(self, world, limits, cycle_s: float, physics_dt: float, scale: float = 0.95,
                 feedforward: bool = True):
        self.world = world
        self.n = world.n_joints
        self.cycle_s, self.dt = cycle_s, physics_dt
        self.v_lim = np.asarray(limits.velocity, dtype=float)
        self.a_lim = np.asarray(limits.acceleration, dtype=float)
        self.j_max = np.asarray(limits.jerk, dtype=float)
        self.v_max, self.a_max = self.v_lim * scale, self.a_lim * scale
        self.lower, self.upper = np.asarray(limits.lower, dtype=float), np.asarray(limits.upper, dtype=float)
        self._otg = Ruckig(self.n)
        self._inp = InputParameter(self.n)
        self._traj = Trajectory(self.n)
        self._inp.max_velocity = self.v_max.tolist()
        self._inp.max_acceleration = self.a_max.tolist()
        self._inp.max_jerk = self.j_max.tolist()
        self._inp.minimum_duration = cycle_s
        self.feedforward = feedforward
        # Actuator i drives arm joint i (the loop writes the command straight into ctrl).
        self._gain = world.model.actuator_gainprm[:, 0].copy()
        self._bias = world.model.actuator_biasprm[:, :3].copy()
        self._ff_data = mujoco.MjData(world.model)
        self.peak_reference = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
        self.sim_q: list[np.ndarray] = []

    def reset(self, q) -> None:
        self.q = np.asarray(q, dtype=float).copy()
        self.qd = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self._t = 0.0
        self._have_traj = False
        self.peak_reference = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
        self.sim_q = []

    def set_target(self, q, qd, qdd) -> None:
        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = self.q.tolist(), self.qd.tolist(), self.qdd.tolist()
        inp.target_position = np.clip(q, self.lower, self.upper).tolist()
        inp.target_velocity = np.clip(qd, -self.v_max, self.v_max).tolist()
        inp.target_acceleration = np.clip(qdd, -self.a_max, self.a_max).tolist()
        res = self._otg.calculate(inp, self._traj)
        if res not in (Result.Working, Result.Finished):
            raise RuntimeError(f"Ruckig failed ({res}) from q={self.q}, qd={self.qd}, qdd={self.qdd}")
        self._t = 0.0
        self._have_traj = True

    def step(self) -> np.ndarray:
        self.sim_q.append(self.world.q.copy())  # the arm's state at this physics instant
        if self._have_traj:
            self._t += self.dt
            p, v, a = (np.asarray(x) for x in self._traj.at_time(self._t))
            jerk = np.max(np.abs(a - self.qdd) / (self.dt * self.j_max))
            self.q, self.qd, self.qdd = np.clip(p, self.lower, self.upper), v, a
            pk = self.peak_reference
            pk["velocity"] = max(pk["velocity"], float(np.max(np.abs(v) / self.v_lim)))
            pk["acceleration"] = max(pk["acceleration"], float(np.max(np.abs(a) / self.a_lim)))
            pk["jerk"] = max(pk["jerk"], float(jerk))
        return self._command()

    def _command(self) -> np.ndarray:
        if not self.feedforward:
            return self.q.copy()
        d, m = self._ff_data, self.world.model
        d.qpos[self.world.qpos_adr] = self.q
        d.qvel[self.world.dof_adr] = self.qd
        d.qacc[self.world.dof_adr] = self.qdd
        mujoco.mj_inverse(m, d)
        force = d.qfrc_inverse[self.world.dof_adr]
        b = self._bias
        return (force - b[:, 0] - b[:, 1] * self.q - b[:, 2] * self.qd) / self._gain
