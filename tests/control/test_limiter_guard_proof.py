"""The limiter's skipped guard checks (a hold proven clear of the position limits) change
nothing: the same targets give bitwise the same reference as checking every step."""

import numpy as np
import pytest

from psvs_sim.control.limits import JointLimiter

DT = 0.002
V, A, J = np.array([1.0, 2.0, 0.5]), np.array([3.0, 5.0, 2.0]), np.array([30.0, 60.0, 10.0])
LO, HI = np.array([-2.0, -1.0, -3.0]), np.array([2.0, 1.0, 3.0])


def trajectory(targets, prove: bool, steps=14, steps_between=(14,)):
    lim = JointLimiter(LO, HI, V, A, J, DT, hold_time=0.028)
    if not prove:
        lim._proof_horizon_steps = np.array([[1]])  # every step checked (a proof covers only its own step)
    lim.reset([0.0, 0.0, 0.0])
    out, skipped, braked = [], 0, 0
    for k, t in enumerate(targets):
        lim.set_target(t)
        for _ in range(steps_between[k % len(steps_between)]):
            skipped += lim._clear_steps > 0
            lim.step()
            braked += lim._inp.per_dof_synchronization is not None  # set only by the guard's brake
            out.append(np.concatenate([lim.q, lim.qd, lim.qdd]))
    return np.array(out), skipped, braked


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_skipped_guard_checks_change_nothing(seed):
    rng = np.random.default_rng(seed)
    # full-speed pushes toward the limits and back, some targets held for several holds
    signs = np.repeat(rng.choice([-1.0, 1.0], size=(6, 3)), 10, axis=0)  # ten targets per direction
    targets = signs * V * rng.uniform(0.2, 1.2, (60, 3))
    every, _, braked = trajectory(targets, prove=False, steps_between=(14, 5, 40))
    proven, skipped, _ = trajectory(targets, prove=True, steps_between=(14, 5, 40))
    assert skipped > 100  # the proof did skip checks...
    assert np.array_equal(every, proven)  # ... and the motion is bitwise the same
    assert np.all(every[:, :3] >= LO) and np.all(every[:, :3] <= HI)
    assert braked > 0  # the guard did brake near a limit in these runs
