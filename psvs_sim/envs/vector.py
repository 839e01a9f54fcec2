"""Many psvs_sim environments stepped in parallel worker processes: the vector env behind
``gym.make_vec("psvs_sim/Servo-v1", num_envs=N)`` (also Track-v1 and Replay-v1).

A psvs_sim step costs about a millisecond, so what a vector env adds per step matters.
Gymnasium's ``AsyncVectorEnv`` gives each env a process, pickles every env's info dict
through its own pipe and merges the dicts key by key in the main process; its
``SyncVectorEnv`` runs all envs on one core. Here the N envs are cut into contiguous
blocks, one per core this process may use (at most N): the main process steps the first
block itself while ``workers`` worker processes step the others (its core would otherwise
wait for theirs). Actions,
observations, rewards and the episode flags live in shared memory; a step is one semaphore
release per worker and one back (cheaper than a pipe's round trip, ``psvs-sim bench --only
vector`` compares; the waiting side polls for :data:`POLL_S` before it sleeps), and each
worker leaves its envs' info dicts, pickled, in a shared mailbox of its own; they are
merged column by column.

The results are ``SyncVectorEnv``'s (Gymnasium's reference): for the same seeds and actions
the same observations, rewards, flags and infos, bitwise (``tests/envs/test_vector.py``), with
Gymnasium's default ``AutoresetMode.NEXT_STEP`` (the step after an episode's end resets that
env and returns its first observation, reward 0, no flags), ``reset(seed=s)`` seeding env i
with s + i, and ``options={"reset_mask": mask}`` resetting only some envs.

Each env is ``gym.make(env_id, **kwargs)`` in its worker (the same wrappers and checks as a
single env), or what a given callable makes. ``call``, ``get_attr`` and ``set_attr`` reach
each env's attributes as in Gymnasium's vector envs, ``apply`` runs a function on some envs
in their workers, and ``step_each`` and ``reset_each`` give the infos as one dict per env
(Stable-Baselines3's form: :mod:`psvs_sim.training.sb3_vec_env`). A worker that fails (a bad
keyword, an error in a step) makes the call raise :class:`~psvs_sim.errors.PsvsSimError` with
the worker's message (the error and the last three frames of its traceback), and the vector
env closes; so does a worker silent for ``CALL_TIMEOUT_S`` (it is terminated first). An
exception of an attribute call (``call``, ``get_attr``, ``apply``) is raised to the caller as
it is, and the vector env stays open. Workers ignore Ctrl-C: the main process handles it and
closes them; they leave when the main process dies.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import time
import traceback
from functools import partial

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from psvs_sim.errors import InvalidInputError, PsvsSimError

#: How long a worker may take to build its envs, and to answer a step or a reset (s); how
#: often a waiting side checks that the other is still alive (s).
START_TIMEOUT_S = 300.0
CALL_TIMEOUT_S = 600.0
LIVENESS_S = 0.25
#: How long a waiting side polls its semaphore before it sleeps on it (s): an answer or the
#: next step that comes within it is taken without a sleeping process's wake-up latency
#: (tens of microseconds on a virtual machine, twice per step); the poll yields the core
#: between tries, so it costs nothing that another process could use.
POLL_S = 0.002
#: Bytes of a worker's mailbox: a command in, the pickled answer (its envs' infos) out.
MAILBOX_BYTES = 1 << 20

#: Python scalars and the dtype ``VectorEnv._add_info`` gives their batch arrays.
_SCALAR_DTYPES = {float: np.dtype(float), int: np.dtype(int), bool: np.dtype(bool)}
_OBJECT = np.dtype(object)  # strings' (and other objects') batch arrays


def _info_layout(keys: tuple, kinds: tuple):
    """How :meth:`PSVSVectorEnv._batch_infos` batches infos of these keys and value types:
    ([(dtype, key indices)], the output's names: each key, then its mask), or None when
    some value is not a scalar or a string (or is ``final_obs``)."""
    dtypes = [_SCALAR_DTYPES.get(k) or (np.dtype(k) if issubclass(k, np.number) else _OBJECT if k is str else None)
              for k in kinds]
    if not keys or "final_obs" in keys or any(d is None for d in dtypes):
        return None
    groups = [(dtype, [k for k, d in enumerate(dtypes) if d == dtype]) for dtype in dict.fromkeys(dtypes)]
    return groups, tuple(name for key in keys for name in (key, f"_{key}"))


def usable_cores() -> int:
    """The cores this process may run on (its affinity where the platform tells it)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class PSVSVectorEnv(VectorEnv):
    """``num_envs`` copies of ``gym.make(env, **env_kwargs)`` (``env`` a registered id), or of
    ``env()`` (``env`` a picklable callable that makes one, e.g. a training env with its
    wrappers), in blocks: the first in this process, one more in each of ``workers`` worker
    processes (default: one fewer than the cores this process may use, at most N - 1; 0 steps
    every env here) (module docstring). ``context``: the multiprocessing start method
    (``forkserver`` where the platform has it: no GL context or thread of this process is
    inherited)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env, num_envs: int, workers: int | None = None, context: str | None = None, **env_kwargs):
        self._workers, self._local, self.closed = [], None, False  # what close() needs, whatever fails below
        self._info_layouts = {}
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise InvalidInputError(f"num_envs must be a positive integer, got {num_envs!r}")
        workers = min(num_envs, usable_cores()) - 1 if workers is None else workers
        if not isinstance(workers, int) or isinstance(workers, bool) or not 0 <= workers < num_envs:
            raise InvalidInputError(f"workers must be an integer from 0 to num_envs - 1 = {num_envs - 1}, got {workers!r}")
        if context is None:
            context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        elif context not in mp.get_all_start_methods():
            raise InvalidInputError(f"context must be one of {mp.get_all_start_methods()}, got {context!r}")
        if isinstance(env, str):
            make = partial(gym.make, env, **env_kwargs)
        elif callable(env) and not env_kwargs:
            make = env
        else:
            raise InvalidInputError("env must be a registered id (with its keywords) or a callable that makes an env "
                                    f"(without keywords), got {type(env).__name__}" + (
                                        f" with {sorted(env_kwargs)}" if env_kwargs else ""))
        probe = make()  # bad keywords are refused here, before any process starts
        env_id = env if isinstance(env, str) else getattr(probe.spec, "id", None) or repr(env)
        try:
            self.single_observation_space, self.single_action_space = probe.observation_space, probe.action_space
            self.spec = probe.spec
        finally:
            probe.close()
        for name, space in (("observation", self.single_observation_space), ("action", self.single_action_space)):
            if not isinstance(space, gym.spaces.Box):
                raise InvalidInputError(f"{env_id}'s {name} space is {type(space).__name__}; the vector env takes Box spaces")
        self.num_envs, self.env_id, self.workers = num_envs, env_id, workers
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None

        ctx = mp.get_context(context)
        obs_space, act_space = self.single_observation_space, self.single_action_space
        self._buffers = {
            "obs": (ctx.RawArray("B", num_envs * obs_space.dtype.itemsize * int(np.prod(obs_space.shape))),
                    obs_space.dtype, (num_envs, *obs_space.shape)),
            "action": (ctx.RawArray("B", num_envs * act_space.dtype.itemsize * int(np.prod(act_space.shape))),
                       act_space.dtype, (num_envs, *act_space.shape)),
            "reward": (ctx.RawArray("B", num_envs * 8), np.dtype(np.float64), (num_envs,)),
            "terminated": (ctx.RawArray("B", num_envs), np.dtype(np.bool_), (num_envs,)),
            "truncated": (ctx.RawArray("B", num_envs), np.dtype(np.bool_), (num_envs,)),
        }
        self._obs, self._action, self._reward, self._terminated, self._truncated = (
            _views(self._buffers)[k] for k in ("obs", "action", "reward", "terminated", "truncated"))
        bounds = np.linspace(0, num_envs, workers + 2).round().astype(int)
        local, *remote = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        try:
            for slots in remote:
                w = _Worker(slots, ctx)
                w.process = ctx.Process(target=_serve, args=(make, slots, self._buffers, w.go, w.done, w.mailbox),
                                        daemon=True,
                                        name=f"psvs_sim-vector-{slots.start}-{slots.stop - 1}")
                w.process.start()
                self._workers.append(w)
            self._local = _Block(make, local, _views(self._buffers))  # built while the workers build theirs
            self._gather(START_TIMEOUT_S, "starting")
        except BaseException:
            self.close()
            raise

    # -- the Gymnasium API -------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every env, or those of ``options["reset_mask"]``; ``seed``: one integer (env i
        gets ``seed + i``), one per env, or None."""
        obs, infos = self.reset_each(seed=seed, options=options)
        return obs, self._batch_infos(infos)

    def step(self, actions):
        obs, reward, terminated, truncated, infos = self.step_each(actions)
        return obs, reward, terminated, truncated, self._batch_infos(infos)

    def reset_each(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """:meth:`reset` with the infos as a list of dicts, one per env (``{}`` for an env the
        mask leaves alone): what per-env consumers such as Stable-Baselines3's vector envs take."""
        self._check_open()
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidInputError(f"reset: {len(seeds)} seeds for {self.num_envs} envs")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise InvalidInputError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) "
                                        f"with some True, got {mask.dtype} {mask.shape}")
        want = np.ones(self.num_envs, bool) if mask is None else mask
        infos = self._dispatch("reset", lambda slots: ([seeds[i] for i in slots], want[slots.start:slots.stop].tolist(),
                                                       options), "resetting")
        return self._obs.copy(), infos

    def step_each(self, actions):
        """:meth:`step` with the infos as a list of dicts, one per env."""
        self._check_open()
        actions = np.asarray(actions, dtype=self.single_action_space.dtype)
        if actions.shape != self.action_space.shape:
            raise InvalidInputError(f"actions must have shape {self.action_space.shape}, got {actions.shape}")
        self._action[:] = actions
        infos = self._dispatch("step", None, "stepping")
        return self._obs.copy(), self._reward.copy(), self._terminated.copy(), self._truncated.copy(), infos

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Each env's attribute ``name`` (found through its wrappers), called with the arguments
        when it is callable, as Gymnasium's vector envs' ``call``."""
        return tuple(self.apply(_env_call, [(name, args, kwargs)] * self.num_envs))

    def get_attr(self, name: str) -> tuple:
        """Each env's attribute ``name`` (found through its wrappers)."""
        return tuple(self.apply(_env_get, [(name,)] * self.num_envs))

    def set_attr(self, name: str, values) -> None:
        """Set ``name`` on each env (through its wrappers): one value for all, or a list of one per env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise InvalidInputError(f"set_attr: {len(values)} values for {self.num_envs} envs")
        self.apply(_env_set, [(name, v) for v in values])

    def apply(self, fn, per_env_args: list) -> list:
        """``fn(env, *per_env_args[i])`` on each env i in its worker, skipping the envs whose
        entry is None (their result is None); ``fn`` must pickle (a module-level function).
        The results, one per env."""
        self._check_open()
        if len(per_env_args) != self.num_envs:
            raise InvalidInputError(f"apply: {len(per_env_args)} argument tuples for {self.num_envs} envs")
        return self._dispatch("apply", lambda slots: (fn, per_env_args[slots.start:slots.stop]),
                              f"applying {getattr(fn, '__name__', fn)!s}")

    def close_extras(self, **kwargs) -> None:
        if self._local is not None:
            self._local.close()
            self._local = None
        for w in self._workers:
            if w.process is not None and w.process.is_alive():
                w.post(("close", None))
        for w in self._workers:
            if w.process is not None:
                w.process.join(timeout=10.0)
                if w.process.is_alive():
                    w.process.terminate()
                    w.process.join(timeout=5.0)
        self._workers = []

    # -- the workers ---------------------------------------------------------------------
    def _dispatch(self, command: str, payload_of, doing: str) -> list:
        """``command`` on every block, the workers' first (the payload of a block from
        ``payload_of(its slots)``, None for a step), then this process's; the results, one per
        env. An error closes the vector env; an exception of an attribute call is raised once
        every block has answered (:meth:`_gather`)."""
        for w in self._workers:
            w.post(None if payload_of is None else (command, payload_of(w.slots)))
        slots = self._local.slots
        try:
            status, local = self._local.run(command, None if payload_of is None else payload_of(slots))
        except Exception as exc:
            self._gather(CALL_TIMEOUT_S, doing)  # the workers' answers, so that they stay in step
            self.close()
            raise PsvsSimError(f"vector env ({self.env_id}), envs {slots.start}-{slots.stop - 1}, while {doing}: "
                               f"{type(exc).__name__}: {exc}") from exc
        out = self._gather(CALL_TIMEOUT_S, doing)
        if status == "raised":
            raise local
        out[slots.start:slots.stop] = local
        return out

    def _gather(self, timeout_s: float, doing: str) -> list:
        """The workers' answers, as one list over the envs; a failed, dead or silent worker
        closes the vector env and raises. An exception that a function of :meth:`apply` (an
        attribute call) raised is raised again here, once every worker has answered; the
        vector env stays open."""
        out, raised = [None] * self.num_envs, None
        for w in self._workers:
            deadline = time.monotonic() + timeout_s
            where = f"the worker of envs {w.slots.start}-{w.slots.stop - 1}"
            while not _acquire(w.done, LIVENESS_S):
                if not w.process.is_alive():
                    self.close()
                    raise PsvsSimError(f"vector env ({self.env_id}): {where} died while {doing}")
                if time.monotonic() > deadline:
                    w.process.terminate()  # busy with the old command, it would read no close
                    self.close()
                    raise PsvsSimError(f"vector env ({self.env_id}): {where} did not answer within {timeout_s:.0f} s "
                                       f"while {doing}")
            status, payload = w.read()
            if status == "error":
                self.close()
                raise PsvsSimError(f"vector env ({self.env_id}), envs {w.slots.start}-{w.slots.stop - 1}, "
                                   f"while {doing}: {payload}")
            if status == "raised":
                raised = raised or payload
                continue
            out[w.slots.start:w.slots.stop] = payload
        if raised is not None:
            raise raised
        return out

    def _batch_infos(self, infos: list[dict]) -> dict:
        """The per-env info dicts in Gymnasium's vector form (``key``: a batch array, ``_key``:
        which envs have it), as ``VectorEnv._add_info`` builds it env by env; when every env has
        the same keys with values of the same scalar or string types (the per-step case) it is
        built column by column, one array per dtype whose rows are the keys' arrays."""
        keys = tuple(infos[0])
        kinds = tuple(map(type, infos[0].values()))
        if all(tuple(info) == keys and tuple(map(type, info.values())) == kinds for info in infos[1:]):
            layout = self._info_layouts.get((keys, kinds))
            if layout is None:
                layout = self._info_layouts[(keys, kinds)] = _info_layout(keys, kinds)
            if layout:
                groups, names = layout
                columns = list(zip(*(info.values() for info in infos)))
                rows = [None] * len(keys)
                for dtype, mine in groups:
                    for k, row in zip(mine, np.array([columns[k] for k in mine], dtype=dtype)):
                        rows[k] = row
                masks = np.ones((len(keys), len(infos)), dtype=np.bool_)
                return dict(zip(names, [a for pair in zip(rows, masks) for a in pair]))
        out = {}  # nested, array-valued, mixed or missing values: the general path
        for i, info in enumerate(infos):
            out = self._add_info(out, info, i)
        return out

    def _check_open(self) -> None:
        if self.closed:
            raise PsvsSimError("the vector env is closed")


class _Worker:
    """The main process's side of one worker: its envs, its semaphores (``go``: a command is in
    the mailbox; ``done``: the answer is) and its mailbox (a length, then pickled bytes; length
    0 is the step command)."""

    def __init__(self, slots: range, ctx):
        self.slots, self.process = slots, None
        self.go, self.done = ctx.Semaphore(0), ctx.Semaphore(0)
        self.mailbox = ctx.RawArray("B", MAILBOX_BYTES)

    def post(self, command) -> None:
        """``command``: None for a step, else a (name, payload) pair."""
        _put(self.mailbox, b"" if command is None else pickle.dumps(command))
        self.go.release()

    def read(self):
        return _get(self.mailbox)


def _acquire(semaphore, timeout_s: float) -> bool:
    """``semaphore.acquire(timeout=timeout_s)``, polling it for the first ``POLL_S``."""
    end = time.perf_counter() + POLL_S
    while True:
        if semaphore.acquire(False):
            return True
        if time.perf_counter() > end:
            return semaphore.acquire(timeout=timeout_s)
        os.sched_yield()


def _put(mailbox, data: bytes) -> None:
    if len(data) + 4 > len(mailbox):
        raise PsvsSimError(f"vector env: a message of {len(data)} bytes does not fit the {len(mailbox)}-byte mailbox")
    view = memoryview(mailbox).cast("B")
    view[4:4 + len(data)] = data
    view[:4] = len(data).to_bytes(4, "little")


def _get(mailbox):
    """The pickled object in ``mailbox``, or None for length 0 (the step command)."""
    view = memoryview(mailbox).cast("B")
    n = int.from_bytes(view[:4], "little")
    return pickle.loads(view[4:4 + n]) if n else None


def _views(buffers: dict) -> dict:
    return {name: np.frombuffer(raw, dtype=dtype).reshape(shape) for name, (raw, dtype, shape) in buffers.items()}


def _env_call(env, name: str, args, kwargs):
    attr = env.get_wrapper_attr(name)
    return attr(*args, **kwargs) if callable(attr) else attr


def _env_get(env, name: str):
    return env.get_wrapper_attr(name)


def _env_set(env, name: str, value) -> None:
    env.set_wrapper_attr(name, value)


class _Block:
    """A contiguous block of the envs (``slots``) and the commands on them, in a worker process
    or in the main one; the envs write into the shared arrays ``views``."""

    def __init__(self, make, slots: range, views: dict):
        self.slots, self.views = slots, views
        self.envs = [make() for _ in slots]
        self.autoreset = [False] * len(self.envs)

    def run(self, command: str, payload):
        """("ok", one result per env) or ("raised", the exception of an attribute call); any
        other exception is the caller's (a failed env)."""
        v = self.views
        obs, action, reward, terminated, truncated = v["obs"], v["action"], v["reward"], v["terminated"], v["truncated"]
        infos = []
        if command == "step":
            for j, (env, i) in enumerate(zip(self.envs, self.slots)):
                if self.autoreset[j]:
                    obs[i], info = env.reset()
                    reward[i], terminated[i], truncated[i] = 0.0, False, False
                else:
                    obs[i], reward[i], terminated[i], truncated[i], info = env.step(action[i].copy())
                self.autoreset[j] = bool(terminated[i] or truncated[i])
                infos.append(info)
        elif command == "reset":
            seeds, want, options = payload
            for j, (env, i) in enumerate(zip(self.envs, self.slots)):
                info = {}
                if want[j]:
                    obs[i], info = env.reset(seed=seeds[j], options=options or None)
                    terminated[i] = truncated[i] = self.autoreset[j] = False
                infos.append(info)
        elif command == "apply":
            fn, per_env_args = payload
            try:
                infos = [None if args is None else fn(env, *args) for env, args in zip(self.envs, per_env_args)]
            except Exception as exc:  # the caller's to handle (e.g. a missing attribute): raised there
                return "raised", exc
        else:
            raise ValueError(f"unknown command {command!r}")
        return "ok", infos

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _serve(make, slots: range, buffers: dict, go, done, mailbox) -> None:
    """One worker: builds the envs of ``slots`` with ``make()`` and serves the main process's commands."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle
    parent = mp.parent_process()

    def answer(status: str, payload) -> None:
        try:
            message = pickle.dumps((status, payload))
        except Exception as exc:  # an exception (of "raised") that does not pickle: its text
            message = pickle.dumps((status, PsvsSimError(f"{type(payload).__name__}: {payload} ({exc})")))
        try:
            _put(mailbox, message)
        except PsvsSimError as exc:
            _put(mailbox, pickle.dumps(("error", str(exc))))
        done.release()

    try:
        block = _Block(make, slots, _views(buffers))
    except Exception as exc:  # the main process says what failed
        answer("error", f"{type(exc).__name__}: {exc}")
        return
    answer("ok", [None] * len(slots))
    while True:
        while not _acquire(go, 1.0):
            if parent is not None and not parent.is_alive():  # the main process is gone
                return
        message = _get(mailbox)
        command, payload = ("step", None) if message is None else message
        if command == "close":
            break
        try:
            answer(*block.run(command, payload))
        except Exception as exc:
            answer("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=-3)}")
    block.close()
