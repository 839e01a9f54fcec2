"""The ports of a run's remote controllers (``--controller tcp://HOST:PORT``).

A remote controller runs in a process of its own, in any language: it is a client of the
protocol ``psvs_sim.remote`` v1 (docs/remote-protocol.md, "Scored runs") connected to a
:class:`psvs_sim.remote.ControllerPort` that the run opens on HOST:PORT. The run owns the
episodes: the same envs, seeds and bookkeeping as for an in-process controller
(:func:`psvs_sim.evaluation.episode.run_episode`), so its rows of ``episodes.csv`` have the
same format and, for the same control law, the same numbers.

* Before anything is written, each remote controller's port listens (its address, with the
  free port chosen for port 0, goes to stderr) and takes its controller's ``hello``,
  waiting at most ``connect_timeout_s`` (None: until Ctrl-C). A controller whose episodes
  are all done (``--resume``) gets no port.
* The episodes run in this process, one at a time (:func:`check_remote_engine`: the local engine,
  one worker): one connection plays them in turn. A client waits for its first episode
  while the controllers before it in the run play theirs.
* An episode begins when its controller's ``reset`` is answered. A controller that
  disconnects (or sends ``close``) inside an episode, or is silent for ``step_timeout_s``,
  ends that episode: the arm brakes to rest and the row's ``end_reason`` is
  ``controller_disconnected`` or ``controller_timeout``, its figures those of the last step
  commanded. The run goes on: the next episode waits for a controller to connect (the
  same one restarted, or another), as does an episode whose controller left before it
  began, for at most ``connect_timeout_s``; past that the run stops with
  :class:`NoControllerError`, the finished episodes kept (``--resume`` continues).
* A port closes after its controller's last episode: its next ``reset`` is answered with
  ``closed``.
"""

from __future__ import annotations

import math
import sys
from contextlib import contextmanager

from psvs_sim.errors import ControllerError, InvalidInputError, PsvsSimError
from psvs_sim.evaluation.episode_envs import episode_env
from psvs_sim.progress import note
from psvs_sim.remote import ControllerPort

#: How long a remote controller may take to answer a step or to ask for its next episode.
STEP_TIMEOUT_S = 60.0
#: How long a port waits, after its controller's last episode, for its next ``reset`` to
#: answer it with ``closed``.
CLOSE_WAIT_S = 5.0


class NoControllerError(PsvsSimError):
    """No controller connected to a remote controller's port in time: the run stops."""


class _Remote:
    """One remote controller's port, and how many of its episodes are still to play."""

    def __init__(self, spec, port, first_task, episodes: int, connect_timeout_s: float | None, log):
        self.spec, self.port, self.first_task, self.remaining = spec, port, first_task, episodes
        self.connect_timeout_s, self.log = connect_timeout_s, log

    @property
    def url(self) -> str:
        host, port = self.port.address
        return f"tcp://[{host}]:{port}" if ":" in host else f"tcp://{host}:{port}"

    def say(self, text: str) -> None:
        note("evaluate", f"controller {self.spec.text!r} {text}", stream=self.log)

    def connect(self, started: bool = False) -> None:
        """Wait for the controller's ``hello`` (on the env of its first episode to play);
        ``started``: the run has begun writing its episodes."""
        t = self.first_task
        env = episode_env(t.scenario, t.spec.obs_mode, t.spec.action_mode, t.max_episode_steps)
        try:
            self.port.accept(env, timeout_s=self.connect_timeout_s)
        except ControllerError:
            kept = "; the finished episodes are kept (--resume continues the run)" if started else ""
            raise NoControllerError(f"controller {self.spec.text!r}: no controller connected to {self.url} within "
                                    f"{self.connect_timeout_s:g} s{kept}") from None
        self.say("connected")


#: spec text -> its open port, while a run goes on: the engines call run_episode with a task
#: alone, and the port (a socket) is no part of a task.
_open: dict[str, _Remote] = {}


def check_remote_engine(specs, engine: str, workers: int) -> None:
    """Refuse remote controllers with an engine that would run episodes elsewhere."""
    remote = [s.text for s in specs if s.kind == "tcp"]
    if remote and (engine != "local" or workers != 1):
        raise InvalidInputError(f"controller {remote[0]!r} plays its episodes over one connection to this process: "
                                f"it needs --engine local and --workers 1 (got --engine {engine}, --workers {workers})")


class RemoteControllers:
    """The ports of a run's remote controllers (module docstring); the options are checked
    here, the ports open in :meth:`listening`."""

    def __init__(self, token: str | None = None, step_timeout_s: float | None = STEP_TIMEOUT_S,
                 connect_timeout_s: float | None = None, announce=None, log=None):
        for name, value in (("step_timeout_s", step_timeout_s), ("connect_timeout_s", connect_timeout_s)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not math.isfinite(value) or value <= 0):
                raise InvalidInputError(f"--{name.replace('_', '-')} must be a number > 0, got {value!r}")
        if token is not None and (not isinstance(token, str) or not token):
            raise InvalidInputError("--token must be a non-empty string")
        self.token, self.step_timeout_s, self.connect_timeout_s = token, step_timeout_s, connect_timeout_s
        self.announce = announce  # called with each port's (host, port) once it listens
        self.log = log if log is not None else sys.stderr

    @contextmanager
    def listening(self, tasks):
        """Open a port for each remote controller of ``tasks`` (the run's episodes still to
        play, in their order) and wait for their controllers; close them all at the end."""
        if _open:
            raise InvalidInputError("a run with remote controllers is already going on in this process")
        counts: dict[str, list] = {}
        for task in tasks:
            if task.spec.kind == "tcp":
                counts.setdefault(task.spec.text, [task, 0])[1] += 1
        try:
            for text, (task, n) in counts.items():
                p = dict(task.spec.params)
                port = ControllerPort(p["host"], p["port"], token=self.token, step_timeout_s=self.step_timeout_s,
                                      log=self.log)
                remote = _open[text] = _Remote(task.spec, port, task, n, self.connect_timeout_s, self.log)
                remote.say(f"listens on {remote.url}; waiting for it to connect")
                if self.announce is not None:
                    self.announce(port.address)
            for remote in list(_open.values()):
                remote.connect()
            yield self
        except BaseException:
            _close_all(0.0)  # a run that stops early does not wait for the controllers' next reset
            raise
        _close_all(CLOSE_WAIT_S)

    def finished(self, spec) -> None:
        """One episode of ``spec`` is recorded; after its controller's last, its port closes."""
        remote = _open.get(spec.text)
        if remote is not None:
            remote.remaining -= 1
            if remote.remaining == 0:
                del _open[spec.text]
                remote.port.close(CLOSE_WAIT_S)


def _close_all(wait_s: float) -> None:
    while _open:
        _open.popitem()[1].port.close(wait_s)


def play(spec, env, seed: int, about: dict):
    """The steps of one episode of ``env`` from ``seed`` played by remote controller
    ``spec``, as :meth:`psvs_sim.remote.ControllerPort.play` gives them. The episode begins
    when the controller's ``reset`` is answered: a controller gone (or silent) before that,
    in this episode or an earlier one, is waited for again (:class:`NoControllerError` past
    ``connect_timeout_s``)."""
    remote = _open.get(spec.text)
    if remote is None:
        raise InvalidInputError(f"controller {spec.text!r} has no open port: remote controllers are played "
                                "within a run (psvs_sim.evaluation.run.evaluate)")
    return _play(remote, env, seed, about)


def _play(remote: _Remote, env, seed: int, about: dict):
    while True:
        if remote.port.conn is None:
            remote.say(f"is gone; waiting on {remote.url} for it to connect again")
            remote.connect(started=True)
        steps = remote.port.play(env, seed, **about)
        try:
            first = next(steps)
        except ControllerError as exc:
            remote.say(f"left before its episode began ({exc})")
            continue
        break
    yield first
    yield from steps
