"""psvs_sim's vector env (gym.make_vec's default for Servo, Track and Replay) against Gymnasium's
SyncVectorEnv, the reference it must equal bitwise: observations, rewards, flags and infos
(values, dtypes, masks) over episodes that end and autoreset, partial resets included; and its
refusals and failures."""

import multiprocessing as mp
import os
import pickle
import re
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from psvs_sim.envs import vector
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


class CountingEnv(gym.Env):
    """The smallest env whose infos can take each form the vector env batches: the observation
    counts the steps, the reward is the action, an episode is 3 steps; ``reset(options={"info":
    form})`` picks the form of its infos (``per_seed``: a key named after the env's reset seed,
    so that envs have different keys of the same type); an action above 1 fails in a helper two
    calls deep. Module level, so that a worker process can build it."""

    observation_space = gym.spaces.Box(-1e6, 1e6, (1,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.seed_, self.form = 0, seed, (options or {}).get("info", "scalar")
        return np.zeros(1), self._info()

    def step(self, action):
        if action[0] > 1.0:
            _fail_deep(action[0])
        self.t += 1
        return np.array([self.t], np.float64), float(action[0]), False, self.t >= 3, self._info()

    def _info(self) -> dict:
        t = self.t
        return {"scalar": {"t": t, "speed": 0.5 * t, "late": t > 1, "name": f"n{t}", "f32": np.float32(t / 4)},
                "per_seed": {f"k{self.seed_}": float(t)},
                "array": {"position": np.full(2, float(t))},
                "empty": {}}[self.form]


def _fail_deep(value):
    _fail(value)


def _fail(value):
    raise ValueError(f"action {value} beyond 1")


def _pause(env, seconds: float) -> None:
    time.sleep(seconds)


def _vector_workers():
    return [p for p in mp.active_children() if p.name.startswith("psvs_sim-vector")]


@pytest.mark.parametrize("form", ["scalar", "per_seed", "array", "empty"])
def test_every_form_of_info_is_batched_as_gymnasiums_sync_env_batches_it(form):
    """The column-by-column batching (one form of keys and value types in every env), and the
    general path for the rest (keys that differ between envs, array values), against
    SyncVectorEnv, on steps, autoresets and a partial reset."""
    native = PSVSVectorEnv(CountingEnv, 3, workers=0)
    sync = gym.vector.SyncVectorEnv([CountingEnv] * 3)
    try:
        o, i = native.reset(seed=11, options={"info": form})
        ro, ri = sync.reset(seed=11, options={"info": form})
        assert np.array_equal(o, ro)
        assert_same_infos(i, ri)
        for t in range(5):
            a = np.array([[0.25], [0.5], [-0.75]], np.float32)
            assert_same_step(native.step(a), sync.step(a))
        mask = np.array([False, True, True])
        o, i = native.reset(seed=[None, 2, 30], options={"info": form, "reset_mask": mask})
        ro, ri = sync.reset(seed=[None, 2, 30], options={"info": form, "reset_mask": mask})
        assert_same_infos(i, ri)
        assert_same_step(native.step(a), sync.step(a))  # keys k2 and k30 differ, k30 sorting before k2 in env 2
    finally:
        native.close()
        sync.close()


def test_a_failing_worker_reports_its_error_with_the_last_three_frames_and_closes_cleanly():
    envs = PSVSVectorEnv(CountingEnv, 2, workers=1)  # env 1 in the worker
    envs.reset(seed=0)
    with pytest.raises(PsvsSimError, match="envs 1-1, while stepping: ValueError: action 2.0 beyond 1") as caught:
        envs.step(np.array([[0.0], [2.0]], np.float32))
    frames = re.findall(r'File "[^"]+", line \d+, in (\w+)', str(caught.value))
    assert frames == ["step", "_fail_deep", "_fail"]  # the innermost three: the env's step and the helpers below it
    assert envs.closed


def test_close_lets_every_worker_finish_and_exit_cleanly():
    envs = PSVSVectorEnv(CountingEnv, 3, workers=2)
    envs.reset(seed=0)
    workers = _vector_workers()
    assert len(workers) == 2
    envs.close()
    assert [p.exitcode for p in workers] == [0, 0]  # told to close, not terminated at the join's timeout


def test_a_silent_worker_times_out_after_the_call_timeout_and_is_terminated(monkeypatch):
    monkeypatch.setattr(vector, "CALL_TIMEOUT_S", 1.5)
    envs = PSVSVectorEnv(CountingEnv, 2, workers=1)
    (worker,) = _vector_workers()
    start = time.monotonic()
    with pytest.raises(PsvsSimError, match="envs 1-1 did not answer within 2 s while applying _pause"):
        envs.apply(_pause, [None, (8.0,)])  # env 0 (here) skipped; env 1's worker sleeps past the timeout
    waited = time.monotonic() - start
    assert 1.5 <= waited < 8.0  # the timeout, not the end of the pause
    worker.join(timeout=5.0)
    assert envs.closed and worker.exitcode == -signal.SIGTERM


def _process_gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in "ZX"  # a zombie has exited
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
def test_workers_leave_when_the_main_process_dies():
    script = ("import sys; sys.path.insert(0, sys.argv[1]); from test_vector import CountingEnv, PSVSVectorEnv; "
              "envs = PSVSVectorEnv(CountingEnv, 3, workers=2); "
              "print(*[w.process.pid for w in envs._workers], flush=True); import time; time.sleep(120)")
    main = subprocess.Popen([sys.executable, "-c", script, str(Path(__file__).parent)], stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in main.stdout.readline().split()]
    try:
        assert len(pids) == 2
        main.kill()  # no close, no cleanup: the workers must notice on their own
        main.wait()
        deadline = time.monotonic() + 10.0  # they look every second
        while not all(map(_process_gone, pids)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert all(map(_process_gone, pids))
    finally:
        main.kill()
        for pid in pids:
            if not _process_gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_a_message_fills_the_mailbox_to_its_last_byte_and_not_beyond():
    message = pickle.dumps(("ok", [1.5, "x"]))
    box = mp.RawArray("B", len(message) + 4)  # a 4-byte length, then the message
    vector._put(box, message)
    assert vector._get(box) == ("ok", [1.5, "x"])
    small = mp.RawArray("B", len(message) + 3)
    with pytest.raises(PsvsSimError, match=f"a message of {len(message)} bytes does not fit the {len(message) + 3}-byte"):
        vector._put(small, message)


@pytest.mark.parametrize("release_after_s", [0.0005, 0.05])
def test_acquire_takes_a_release_within_the_poll_and_after_it(release_after_s):
    # within POLL_S the release is found by polling, after it by the blocking acquire
    import threading

    assert vector.POLL_S < 0.05
    sem = mp.get_context("spawn").Semaphore(0)
    timer = threading.Timer(release_after_s, sem.release)
    t0 = time.perf_counter()
    timer.start()
    assert vector._acquire(sem, 5.0)
    assert release_after_s <= time.perf_counter() - t0 < 2.0
    assert not sem.acquire(False)  # the one release was taken once


def test_acquire_times_out_without_a_release():
    sem = mp.get_context("spawn").Semaphore(0)
    t0 = time.perf_counter()
    assert not vector._acquire(sem, 0.05)
    assert time.perf_counter() - t0 >= 0.05 + vector.POLL_S - 1e-3
