import numpy as np
import pytest

from psvs_sim.control.limits import JointLimiter
from psvs_sim.errors import InvalidInputError

DT = 0.002
V, A, J = np.array([1.0, 2.0, 0.5]), np.array([3.0, 5.0, 2.0]), np.array([30.0, 60.0, 10.0])
LO, HI = np.array([-2.0, -1.0, -3.0]), np.array([2.0, 1.0, 3.0])


def make(hold=0.028, lo=LO, hi=HI):
    lim = JointLimiter(lo, hi, V, A, J, DT, hold_time=hold)
    lim.reset([0.0, 0.0, 0.0])
    return lim


def run(lim, targets, steps_per_target=14):
    """Record (q, qd, qdd) after every step while holding each target."""
    qs, qds, qdds = [lim.q.copy()], [lim.qd.copy()], [lim.qdd.copy()]
    for t in targets:
        lim.set_target(t)
        for _ in range(steps_per_target):
            lim.step()
            qs.append(lim.q.copy())
            qds.append(lim.qd.copy())
            qdds.append(lim.qdd.copy())
    return np.array(qs), np.array(qds), np.array(qdds)


def assert_within_limits(q, qd, qdd):
    assert np.all(np.abs(qd) <= V * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= A * (1 + 1e-9))
    jerk = np.diff(qdd, axis=0) / DT
    assert np.all(np.abs(jerk) <= J * (1 + 1e-6))
    # the position is the integral of the velocity (no jumps)
    assert np.all(np.abs(np.diff(q, axis=0)) <= V * DT * (1 + 1e-9))
    assert np.all(q >= LO) and np.all(q <= HI)


@pytest.mark.parametrize("seed", range(6))
def test_random_targets_stay_within_limits(seed):
    rng = np.random.default_rng(seed)
    lim = make()
    targets = rng.uniform(-3, 3, (150, 3)) * V  # often beyond the limit, abrupt reversals
    # targets held for fewer steps than the declared hold time too
    assert_within_limits(*run(lim, targets, steps_per_target=int(rng.integers(1, 15))))


def test_reaches_target_velocity_without_overshoot():
    lim = make(lo=-10 * HI, hi=10 * HI)
    _, qd, _ = run(lim, [V * 5] * 40)  # clamped to the velocity limit
    np.testing.assert_allclose(qd[-1], V, atol=1e-9)
    assert np.all(qd <= V + 1e-12)


def test_brakes_before_position_limit():
    lim = make()
    q, qd, qdd = run(lim, [np.array([1.0, 2.0, 0.5])] * 300)
    assert_within_limits(q, qd, qdd)
    assert np.all(q[-1] < HI) and np.all(q[-1] > HI - 0.2)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)


def test_stop_time_matches_jerk_limited_braking():
    lim = make(lo=-10 * HI, hi=10 * HI)
    run(lim, [V] * 100)
    lim.stop()
    steps = 0
    while not lim.at_rest:
        lim.step()
        steps += 1
        assert np.all(np.abs(lim.qd) <= V) and np.all(np.abs(lim.qdd) <= A * (1 + 1e-9))
    # from v at zero acceleration, the slowest joint needs v/a + a/j (v > a^2/j for all three)
    expect = np.max(V / A + A / J)
    assert steps * DT == pytest.approx(expect, abs=2 * DT)


def test_nonfinite_target_brakes_and_is_flagged():
    lim = make()
    run(lim, [V * 0.8] * 50)
    used = lim.set_target([np.nan, 0.3, np.inf])
    assert lim.last_nonfinite
    np.testing.assert_array_equal(used, 0.0)
    q, qd, qdd = run(lim, [[np.nan, np.inf, -np.inf]] * 60)
    assert np.all(np.isfinite(q))
    assert_within_limits(q, qd, qdd)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    lim.set_target([0.1, 0.1, 0.1])
    assert not lim.last_nonfinite


def test_bad_inputs():
    lim = make()
    assert not lim.last_nonfinite and not JointLimiter(LO, HI, V, A, J, DT).last_nonfinite
    with pytest.raises(InvalidInputError, match="shape"):
        lim.set_target([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="shape"):
        lim.set_target([0.0, 0.0])
    with pytest.raises(InvalidInputError, match="within the joint limits"):
        lim.reset([5.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="upper"):
        JointLimiter(HI, LO, V, A, J, DT)
    with pytest.raises(InvalidInputError, match="velocity"):
        JointLimiter(LO, HI, -V, A, J, DT)
    with pytest.raises(InvalidInputError, match="scale"):
        JointLimiter(LO, HI, V, A, J, DT, scale=1.5)
    with pytest.raises(InvalidInputError, match="upper"):  # an empty range
        JointLimiter(LO, np.array([2.0, -1.0, 3.0]), V, A, J, DT)
    for k, name in enumerate(("velocity", "acceleration", "jerk")):
        limits = [V.copy(), A.copy(), J.copy()]
        limits[k][1] = 0.0
        with pytest.raises(InvalidInputError, match=f"{name} limits must be > 0"):
            JointLimiter(LO, HI, *limits, DT)
    # the limits themselves are inside
    for q in (LO, HI):
        lim.reset(q)
        np.testing.assert_array_equal(lim.q, q)


def test_from_limits_is_the_limiter_of_those_limits_at_full_scale():
    from types import SimpleNamespace

    limits = SimpleNamespace(lower=LO, upper=HI, velocity=V, acceleration=A, jerk=J)
    a, b = JointLimiter.from_limits(limits, DT, hold_time=0.028), make()
    a.reset([0.0, 0.0, 0.0])
    np.testing.assert_array_equal(a.v_max, V)
    np.testing.assert_array_equal(a.a_max, A)
    np.testing.assert_array_equal(run(a, [V * 5] * 30)[1], run(b, [V * 5] * 30)[1])
    np.testing.assert_array_equal(JointLimiter.from_limits(limits, DT, scale=0.5).v_max, 0.5 * V)


def test_a_new_limiter_rests_inside_any_valid_range():
    # Ranges away from 0 and 1 rad (a joint whose travel is [2, 3] rad): the limiter is built at
    # rest inside them, before any reset.
    lo, hi = np.array([2.0, -3.0, 0.1]), np.array([3.0, -2.5, 0.2])
    lim = JointLimiter(lo, hi, V, A, J, DT)
    assert np.all(lim.q >= lo) and np.all(lim.q <= hi) and lim.at_rest


def test_at_rest_means_speed_and_acceleration_strictly_below_1e_9():
    lim = make()
    for qd, qdd, rest in ((0.0, 0.0, True), (0.0, 0.5e-9, True), (0.5e-9, 0.0, True),
                          (0.0, 1e-9, False), (1e-9, 0.0, False), (0.0, -2e-9, False)):
        lim.reset([0.0, 0.0, 0.0], [qd, 0.0, 0.0], [0.0, qdd, 0.0])
        assert lim.at_rest is rest


def test_brake_bound_is_the_speed_that_stops_jerk_limited_within_the_room():
    # Documented: near a limit the target is clamped to the speed v from which a joint at zero
    # acceleration stops, jerk-limited, within the room less the margin (the travel at full
    # speed while the target holds, plus one step): d(v) = v^2 / (2 a) + v a / (2 j).
    hold = 0.028
    lim = JointLimiter(LO, HI, V, A, J, DT, hold_time=hold)
    q = HI - np.array([0.15, 0.3, 0.08])  # rooms within which full speed could not stop
    lim.reset(q)
    used = lim.set_target(V)
    room = HI - q - V * (hold + DT)
    assert np.all(used < V)
    np.testing.assert_allclose(used ** 2 / (2 * A) + used * A / (2 * J), room, rtol=1e-12)
    lim.reset(LO + (HI - q))  # the same rooms toward the lower limits
    np.testing.assert_allclose(lim.set_target(-V), -used, rtol=1e-12)


def test_scale_shrinks_the_velocity_and_acceleration_limits():
    lim = JointLimiter(-10 * HI, 10 * HI, V, A, J, DT, scale=0.5, hold_time=0.028)
    lim.reset([0.0, 0.0, 0.0])
    qs, qd, qdd = run(lim, [V * 5] * 60)
    np.testing.assert_allclose(qd[-1], 0.5 * V, atol=1e-9)  # the velocity limit halved
    # Never past the halved acceleration limit, reached by the joint whose profile is the longest
    # (joint 1: Ruckig stretches the others to its duration).
    assert np.max(np.abs(qdd) / (0.5 * A)) == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(np.diff(qdd, axis=0)) / DT <= J * (1 + 1e-6))  # the jerk limit is not scaled


def test_stopping_distance_bounds_ruckigs_own_braking():
    """``_stopping_distance`` against Ruckig's time-optimal braking to rest (velocity interface)
    from states that move toward +, or move away but accelerate toward + (they reverse)."""
    from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

    from psvs_sim.control.limits import _stopping_distance

    a, j = 3.0, 30.0
    for v, acc in [(1.0, 0.0), (0.5, 2.0), (0.3, -2.0), (-0.05, 3.0), (0.0, 1.5), (-0.08, 3.0), (0.0, 0.8)]:
        otg, inp, out = Ruckig(1, DT), InputParameter(1), OutputParameter(1)
        inp.control_interface = ControlInterface.Velocity
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [10.0], [a], [j]
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v], [acc]
        inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
        farthest = 0.0
        while otg.update(inp, out) == Result.Working:
            out.pass_to_input(inp)
            farthest = max(farthest, inp.current_position[0])
        out.pass_to_input(inp)
        farthest = max(farthest, inp.current_position[0])
        d = _stopping_distance(np.array([v]), np.array([acc]), np.array([a]), np.array([j]))[0]
        assert 0.0 < farthest <= d  # every state here travels toward +: a bound of 0 would be wrong
    # The documented bound by hand (a = 3, j = 30): v_peak = max(v, 0) + max(acc, 0)^2 / (2 j),
    # d = v_peak (max(acc, 0) + a) / j + v_peak^2 / (2 a).
    states = np.array([(1.0, 0.0), (-0.05, 3.0), (0.3, -0.5), (0.5, 1.5)])
    by_hand = [1.0 * 3 / 30 + 1.0 / 6,  # v_peak 1
               0.15 * 6 / 30 + 0.15**2 / 6,  # v_peak 9 / 60
               0.3 * 3 / 30 + 0.3**2 / 6,  # a braking joint: counted as at zero acceleration
               0.5375 * 4.5 / 30 + 0.5375**2 / 6]  # v_peak 0.5 + 2.25 / 60
    np.testing.assert_allclose(_stopping_distance(states[:, 0], states[:, 1], np.full(4, a), np.full(4, j)),
                               by_hand, rtol=1e-14)
    # at rest, or moving away and not accelerating toward +: no travel toward + at all
    np.testing.assert_array_equal(_stopping_distance(np.array([0.0, -0.5, -0.5]), np.array([0.0, 0.0, -1.0]),
                                                     np.full(3, a), np.full(3, j)), 0.0)


@pytest.mark.parametrize("side, room, v0, travel, rest", [(1.0, 0.32, 0.8, 0.2879, (0.5, 2.7)),
                                                          (-1.0, 0.32, 0.8, 0.2879, (-0.5, -2.7)),
                                                          (1.0, 0.451, 1.0, 0.3879, (0.0, -0.4))])
def test_guard_brakes_a_joint_whose_acceleration_would_carry_it_past_the_limit(side, room, v0, travel, rest):
    # Joint 0 (1 rad/s, 3 rad/s^2, 30 rad/s^3) ``room`` from a limit at v0 toward it and still
    # accelerating at 3 rad/s^2: the target clamp (which assumes zero acceleration) lets a
    # full-speed target through, but this motion needs ``travel`` to stop (Ruckig's own
    # time-optimal brake below). Documented: the guard makes its target zero and it brakes on
    # its own, time-optimally, to rest inside the limit; the resting joints stay at rest. At
    # 0.451 rad (full speed and acceleration: a bound of 0.45 rad) the room is just within the
    # guard's reach (0.45 + one step), and the joint just beyond the clamp's guard distance.
    from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

    limit = HI[0] if side > 0 else LO[0]
    q0 = limit - side * room
    lim = JointLimiter(LO, HI, V, A, J, DT, hold_time=0.028)
    # the resting joints near the same side's limits too (within the guard's reach, no brake
    # needed), or far from both (only joint 0 within reach)
    lim.reset([q0, *rest], [side * v0, 0.0, 0.0], [side * 3.0, 0.0, 0.0])
    used = lim.set_target([side * 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(used, 0.0)
    steps = 0
    while not lim.at_rest:
        lim.step()
        steps += 1
        assert side * (lim.q[0] - limit) <= 0.0 and steps < 2000
    otg, inp, out = Ruckig(1, DT), InputParameter(1), OutputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V[0]], [A[0]], [J[0]]
    inp.current_position, inp.current_velocity, inp.current_acceleration = [q0], [side * v0], [side * 3.0]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    while otg.update(inp, out) == Result.Working:
        out.pass_to_input(inp)
    out.pass_to_input(inp)
    assert lim.q[0] == pytest.approx(inp.current_position[0], abs=1e-9)
    assert side * (inp.current_position[0] - q0) == pytest.approx(travel, abs=1e-4)
    np.testing.assert_allclose(lim.q[1:], rest, atol=1e-12)


def test_only_the_braking_joint_leaves_the_time_synchronisation():
    # Joint 0 braked by the guard (the first case above) while joints 1 and 2 speed up from
    # rest to 1.0 and 0.3 rad/s (time-optimal alone: 1 / 5 + 5 / 60 = 0.283 s and
    # 2 sqrt(0.3 / 10) = 0.346 s). Joint 0 brakes on its own; the other two stay synchronised
    # with each other (Ruckig's time synchronisation): they reach their targets on one step.
    lim = JointLimiter(LO, HI, V, A, J, DT, hold_time=0.028)
    lim.reset([HI[0] - 0.32, 0.3, -0.4], [0.8, 0.0, 0.0], [3.0, 0.0, 0.0])
    used = lim.set_target([1.0, 1.0, 0.3])
    np.testing.assert_array_equal(used, [0.0, 1.0, 0.3])
    reached = [None] * 3
    for k in range(1, 600):
        lim.step()
        for i, t in enumerate(used):
            if reached[i] is None and abs(lim.qd[i] - t) < 1e-9 and abs(lim.qdd[i]) < 1e-9:
                reached[i] = k
    assert reached[1] == reached[2] and reached[2] * DT >= 0.346 - DT
    assert lim.q[0] < HI[0]
