"""psvs_sim's vector env (gym.make_vec's default for Servo, Track and Replay) against Gymnasium's
SyncVectorEnv, the reference it must equal bitwise: observations, rewards, flags and infos
(values, dtypes, masks) over episodes that end and autoreset, partial resets included; and its
refusals and failures."""

import multiprocessing as mp
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

from psvs_sim.envs.vector import PSVSVectorEnv
from psvs_sim.errors import InvalidInputError, PsvsSimError


def assert_same_infos(got: dict, want: dict):
    assert list(got) == list(want)
    for key, value in want.items():
        if isinstance(value, dict):
            assert_same_infos(got[key], value)
        else:
            assert got[key].dtype == value.dtype and got[key].shape == value.shape, key
            assert np.array_equal(got[key], value), (key, got[key], value)


def assert_same_step(got, want):
    for g, w in zip(got[:4], want[:4]):
        assert g.dtype == w.dtype and np.array_equal(g, w)
    assert_same_infos(got[4], want[4])


@pytest.mark.parametrize("env_id,kwargs", [
    ("psvs_sim/Servo-v1", {}), ("psvs_sim/Track-v1", {"obs_mode": "features"}),
    pytest.param("psvs_sim/Replay-v1", {}, marks=pytest.mark.slow),  # each env plans its path: about a minute
])
def test_the_native_vector_env_equals_gymnasiums_sync_one(env_id, kwargs):
    native = gym.make_vec(env_id, num_envs=3, workers=2, max_episode_steps=9, **kwargs)
    sync = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", max_episode_steps=9, **kwargs)
    try:
        assert isinstance(native, PSVSVectorEnv) and native.workers == 2
        assert native.observation_space == sync.observation_space and native.action_space == sync.action_space
        assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
        o, i = native.reset(seed=11)
        ro, ri = sync.reset(seed=11)
        assert np.array_equal(o, ro)
        assert_same_infos(i, ri)
        rng = np.random.default_rng(3)
        ends = 0
        for t in range(24):  # two episodes of 9 steps each, and the autoreset steps after them
            a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            got, want = native.step(a), sync.step(a)
            assert_same_step(got, want)
            ends += int(want[3].sum())
            if t == 13:  # some envs only, seeded anew
                mask = np.array([True, False, True])
                o, i = native.reset(seed=[5, None, 7], options={"reset_mask": mask})
                ro, ri = sync.reset(seed=[5, None, 7], options={"reset_mask": mask})
                assert np.array_equal(o, ro)
                assert_same_infos(i, ri)
                assert not i["_sim_time_s"][1] and i["_sim_time_s"][0]
        assert ends >= 3  # truncations and autoresets were compared
    finally:
        native.close()
        sync.close()


def test_bad_input_is_refused_before_any_worker_starts():
    before = len(mp.active_children())
    for kwargs, words in [({"num_envs": 0}, "num_envs"), ({"num_envs": 2, "workers": 2}, "workers"),
                          ({"num_envs": 2, "workers": -1}, "workers"), ({"num_envs": 2, "context": "telepathy"}, "context"),
                          ({"num_envs": 2, "obs_mode": "bogus"}, "obs_mode")]:
        with pytest.raises(InvalidInputError, match=words):
            PSVSVectorEnv("psvs_sim/Servo-v1", **kwargs)
    assert len(mp.active_children()) == before


def test_wrong_calls_a_dead_worker_and_close():
    envs = gym.make_vec("psvs_sim/Servo-v1", num_envs=2, workers=1)  # env 0 here, env 1 in the worker
    envs.reset(seed=0)
    with pytest.raises(InvalidInputError, match=r"actions must have shape \(2, 6\)"):
        envs.step(np.zeros((3, 6), np.float32))
    with pytest.raises(InvalidInputError, match="3 seeds for 2 envs"):
        envs.reset(seed=[1, 2, 3])
    envs.step(np.zeros((2, 6), np.float32))  # still usable after refused calls
    assert envs.get_attr("render_mode") == (None, None) and envs.call("action_mode") == ("twist", "twist")
    envs.set_attr("operator_note", ["left", "right"])
    for values in (["a"], ["a", "b", "c"]):  # fewer and more than one per env, refused before any env is touched
        with pytest.raises(InvalidInputError, match=f"set_attr: {len(values)} values for 2 envs"):
            envs.set_attr("operator_note", values)
        with pytest.raises(InvalidInputError, match=f"apply: {len(values)} argument tuples for 2 envs"):
            envs.apply(getattr, [(v,) for v in values])
    assert envs.get_attr("operator_note") == ("left", "right")
    assert envs.call("get_wrapper_attr", "operator_note") == ("left", "right")
    with pytest.raises(AttributeError, match="no_such_attribute"):  # the caller's error, as it was raised
        envs.get_attr("no_such_attribute")
    assert envs.get_attr("operator_note") == ("left", "right")  # and the envs go on
    (worker,) = [p for p in mp.active_children() if p.name == "psvs_sim-vector-1-1"]  # env 1's worker
    worker.kill()
    worker.join()
    with pytest.raises(PsvsSimError, match="envs 1-1 died"):
        envs.step(np.zeros((2, 6), np.float32))
    assert envs.closed and not any(p.is_alive() for p in mp.active_children() if p.name.startswith("psvs_sim-vector"))
    with pytest.raises(PsvsSimError, match="closed"):
        envs.step(np.zeros((2, 6), np.float32))


def test_a_callable_that_makes_the_env_gives_the_same_envs():
    made = PSVSVectorEnv(partial(gym.make, "psvs_sim/Servo-v1", obs_mode="features"), 2, workers=0)  # all here
    sync = gym.make_vec("psvs_sim/Servo-v1", num_envs=2, vectorization_mode="sync", obs_mode="features")
    try:
        assert made.env_id == "psvs_sim/Servo-v1"
        assert np.array_equal(made.reset(seed=4)[0], sync.reset(seed=4)[0])
        for _ in range(3):
            a = np.full((2, 6), 0.4, np.float32)
            assert_same_step(made.step(a), sync.step(a))
    finally:
        made.close()
        sync.close()
    with pytest.raises(InvalidInputError, match="without keywords"):
        PSVSVectorEnv(partial(gym.make, "psvs_sim/Servo-v1"), 2, obs_mode="features")
