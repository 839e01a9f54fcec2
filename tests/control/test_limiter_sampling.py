"""The limiter samples one Ruckig trajectory per target (``Trajectory.at_time``) instead of
calling ``Ruckig.update`` every step: its reference must be the one per-step ``update`` calls
give for the same targets (Ruckig's own streaming, the independent truth), near the position
limits (the guard braking with per-joint synchronisation) as well as away from them."""

import numpy as np
import pytest
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

from psvs_sim.control.limits import JointLimiter

DT = 0.002
V, A, J = np.array([1.0, 2.0, 0.5]), np.array([3.0, 5.0, 2.0]), np.array([30.0, 60.0, 10.0])
LO, HI = np.array([-2.0, -1.0, -3.0]), np.array([2.0, 1.0, 3.0])


class StreamedRuckig:
    """Plain per-step ``Ruckig.update`` streaming with the velocity interface."""

    def __init__(self, q0):
        self.otg, self.inp, self.out = Ruckig(3, DT), InputParameter(3), OutputParameter(3)
        self.inp.control_interface = ControlInterface.Velocity
        self.inp.max_velocity, self.inp.max_acceleration, self.inp.max_jerk = V.tolist(), A.tolist(), J.tolist()
        self.inp.target_acceleration = [0.0] * 3
        self.inp.current_position, self.inp.current_velocity, self.inp.current_acceleration = list(q0), [0.0] * 3, [0.0] * 3

    def step(self, target, sync):
        self.inp.target_velocity, self.inp.per_dof_synchronization = target, sync
        assert self.otg.update(self.inp, self.out) in (Result.Working, Result.Finished)
        self.out.pass_to_input(self.inp)
        return np.array([self.inp.current_position, self.inp.current_velocity, self.inp.current_acceleration])


@pytest.mark.parametrize("seed", [0, 1, 2, 4])  # seeds whose pushes reach the limits
def test_sampled_reference_equals_per_step_updates(seed):
    rng = np.random.default_rng(seed)
    lim = JointLimiter(LO, HI, V, A, J, DT, hold_time=0.028)
    lim.reset([0.0, 0.0, 0.0])
    ref = StreamedRuckig([0.0, 0.0, 0.0])
    # pushes toward the limits and back, repeated targets (no new trajectory), stops, NaN
    signs = np.repeat(rng.choice([-1.0, 1.0], size=(8, 3)), 8, axis=0)
    targets = list(signs * V * rng.uniform(0.2, 1.2, (64, 3)))
    targets[10:14] = [targets[9]] * 4
    targets[30] = np.array([np.nan, 0.0, 0.0])
    worst, braked, steps = 0.0, 0, 0
    for k, t in enumerate(targets):
        if k % 17 == 16:
            lim.stop()
        else:
            lim.set_target(t)
        for _ in range(int(rng.integers(1, 40))):
            lim.step()
            # the target (and synchronisation) the limiter used for this step, given to Ruckig
            sync = lim._inp.per_dof_synchronization
            braked += sync is not None
            expect = ref.step(lim._inp.target_velocity, sync)
            got = np.array([lim.q, lim.qd, lim.qdd])
            worst = max(worst, float(np.max(np.abs(got - expect))))
            steps += 1
    assert worst == 0.0, worst  # bitwise: the same trajectories, sampled at the same times
    assert braked > 0 and steps > 500  # the guard's braking was exercised
