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


class CheckedEveryStep(JointLimiter):
    """The reference: the guard checked at every set_target and before every step, whatever
    the skip count says (the skip logic of ``step`` bypassed)."""

    def set_target(self, qd_target):
        self._clear_steps = 0
        return super().set_target(qd_target)

    def step(self):
        if self._guarded:
            self._clear_steps = 0
            self._guard_limits()
        self._clear_steps = 10**9  # step's own check skipped: done above
        try:
            return super().step()
        finally:
            self._clear_steps = 0


@pytest.mark.parametrize("seed, steps_between", [(12, (13, 3, 14)), (0, (14, 5, 40)), (1, (7, 1, 14))])
def test_a_check_after_a_lapsed_proof_is_not_skipped(seed, steps_between):
    # Against the guard checked at every step: checks right after a proven horizon ends, or
    # after one that proved nothing, must run (on seed 12, skipping one brakes 0.12 rad/s late),
    # and set_target returns the braked target.
    rng = np.random.default_rng(seed)
    signs = np.repeat(rng.choice([-1.0, 1.0], size=(6, 3)), 10, axis=0)
    targets = signs * V * rng.uniform(0.2, 1.2, (60, 3))
    runs = []
    for cls in (CheckedEveryStep, JointLimiter):
        lim = cls(LO, HI, V, A, J, DT, hold_time=0.028)
        lim.reset([0.0, 0.0, 0.0])
        out, used = [], []
        for k, t in enumerate(targets):
            used.append(lim.set_target(t).copy())
            for _ in range(steps_between[k % len(steps_between)]):
                lim.step()
                out.append(np.concatenate([lim.q, lim.qd, lim.qdd]))
        runs.append((np.array(out), np.array(used)))
    (ref, ref_used), (got, got_used) = runs
    assert np.array_equal(ref, got) and np.array_equal(ref_used, got_used)
    assert np.any(ref_used != targets)  # the clamps and the guard did act


def test_the_proven_horizon_holds_against_ruckigs_motion_at_full_push():
    """``_prove_clear``'s claim against Ruckig's own motion: from states near the upper limit
    (at rest, moving either way, accelerating either way), pushed toward the limit at full
    speed, no check skipped on the strength of the proof would have braked (the joint with
    the largest jerk: its acceleration grows fastest)."""
    from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig

    from psvs_sim.control.limits import _stopping_distance

    v_max, a_max, j_max = 2.0, 5.0, 60.0
    lim = JointLimiter([-1.0], [1.0], [v_max], [a_max], [j_max], DT, hold_time=0.028)
    proofs = 0
    for q0 in np.linspace(0.5, 0.95, 10):
        for v0 in np.linspace(-v_max, v_max, 5):
            for a0 in np.linspace(-a_max, a_max, 5):
                room = np.array([1.0 - q0, q0 + 1.0]) - v_max * DT
                skipped = lim._prove_clear(np.array([v0, -v0]), np.array([a0, -a0]), room)
                proofs += skipped > 0
                otg, inp, out = Ruckig(1, DT), InputParameter(1), OutputParameter(1)
                inp.control_interface = ControlInterface.Velocity
                inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
                inp.current_position, inp.current_velocity, inp.current_acceleration = [q0], [v0], [a0]
                inp.target_velocity, inp.target_acceleration = [v_max], [0.0]
                for _ in range(skipped):
                    otg.update(inp, out)
                    out.pass_to_input(inp)
                    (q,), (v,), (a,) = inp.current_position, inp.current_velocity, inp.current_acceleration
                    d = _stopping_distance(np.array([v]), np.array([a]), np.array([a_max]), np.array([j_max]))[0]
                    assert d < 1.0 - q - v_max * DT, (q0, v0, a0, skipped)
    assert proofs > 50  # 66 of these 250 states prove some steps clear
