"""Scoring a controller that runs behind a socket: the caller owns the episodes.

The robot server (:mod:`psvs_sim.remote.server`) lets its client choose seeds and scenario
overrides. To score a controller (``psvs-sim evaluate --controller tcp://HOST:PORT``, or a
suite played for whoever connects), the caller chooses them: it makes each episode's
Servo-v1 env, and a :class:`ControllerPort` plays the episode with the connected controller
client, in lockstep, over the same protocol (``psvs_sim.remote`` v1: the client sends
``hello``, then ``reset`` and ``act`` as always; its ``reset`` may not name a seed, the
scenario or options, the reply's ``episode`` says which episode it got). The caller sees
every step as ``env.step`` returns it, so it measures what it measures of any controller::

    port = ControllerPort("127.0.0.1", 5555)        # listens (another host needs token=)
    port.accept(env)                                 # the controller's hello (env: the action layout)
    for obs, reward, terminated, truncated, info in port.play(env, seed, variation="latency_ms=100"):
        ...                                          # per step, after env.step; the first is the reset
    port.close()                                     # the client's next reset is answered with `closed`

A controller that disconnects, or is silent for ``step_timeout_s``, ends its episode with a
:class:`~psvs_sim.errors.ControllerError` (reason ``controller_disconnected`` or
``controller_timeout``) after the arm has braked to rest; a malformed message gets its error
reply and the episode goes on.
"""

from __future__ import annotations

import select
import socket
import sys
import time

from psvs_sim.errors import ControllerError, InvalidInputError
from psvs_sim.remote import messages as M
from psvs_sim.remote import protocol as P
from psvs_sim.remote.arm import brake_to_rest
from psvs_sim.remote.framing import Connection
from psvs_sim.remote.server import SEND_TIMEOUT_S, is_loopback


class ControllerPort:
    """Listen on ``host:port`` for one controller client (module docstring)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, token: str | None = None,
                 step_timeout_s: float | None = None, log=None):
        if not is_loopback(host) and not token:
            raise InvalidInputError(f"controller port {host}: another host than the loopback needs a token")
        self.token, self.step_timeout_s = token, step_timeout_s
        self._log = log if log is not None else sys.stderr
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            self._listener = socket.create_server((host, port), family=family)
        except OSError as exc:
            raise InvalidInputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.address = self._listener.getsockname()[:2]
        self.conn: Connection | None = None
        self.image_hw = None
        self.episodes = 0
        self._reset_pending = False

    # ------------------------------------------------------------------ connection
    def accept(self, env, timeout_s: float | None = None) -> None:
        """Wait for a controller's connection and valid ``hello`` (its action mode must be
        ``env``'s); a refused hello is answered and waited for again."""
        if env.unwrapped.obs_mode != "pose":
            raise InvalidInputError("ControllerPort plays Servo-v1 envs of obs_mode 'pose' (the messages carry every "
                                    f"observation), got {env.unwrapped.obs_mode!r}")
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if self.conn is None:
                left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
                if not select.select([self._listener], [], [], left)[0]:
                    raise ControllerError("controller_timeout", f"no controller connected to "
                                          f"tcp://{self.address[0]}:{self.address[1]} within {timeout_s} s")
                sock, _ = self._listener.accept()
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                sock.settimeout(SEND_TIMEOUT_S)
                self.conn = Connection(sock)
            try:
                msg = self._next_message()
                M.message_type(msg, False)
                action_mode, want_image = M.parse_hello(msg, self.token)
                if action_mode != env.unwrapped.action_mode:
                    raise P.ProtocolError("bad_field", f"action_mode: this evaluation's env takes "
                                          f"{env.unwrapped.action_mode!r} actions", "action_mode")
                self.image_hw = M.image_size(env, want_image)
            except P.ProtocolError as exc:
                self.conn.send(exc.reply())
                if exc.code == "unauthorized":
                    self._drop()
                continue
            except ControllerError:
                self._drop()  # gone before its hello: wait for another
                continue
            self.conn.send(M.hello_reply(env, "lockstep", action_mode, self.image_hw, 0))
            return

    def _drop(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        self._reset_pending = False

    def _next_message(self) -> dict:
        """The controller's next well-formed message; malformed ones are answered here, other
        connections get ``busy``."""
        while True:
            line = self.conn.next_line()
            if isinstance(line, P.ProtocolError):
                self.conn.send(line.reply())
                continue
            if line is not None:
                try:
                    return P.decode(line)
                except P.ProtocolError as exc:
                    self.conn.send(exc.reply())
                    continue
            ready = select.select([self.conn.sock, self._listener], [], [], self.step_timeout_s)[0]
            if not ready:
                raise ControllerError("controller_timeout", f"the controller sent nothing for {self.step_timeout_s} s")
            # the controller's own socket first: a controller that left and reconnects at once
            # is the next one, not a busy second
            if self.conn.sock in ready:
                try:
                    alive = self.conn.fill()
                except TimeoutError:
                    continue
                if not alive:
                    raise ControllerError("controller_disconnected", "the controller disconnected")
            if self._listener in ready:
                self._refuse_busy()

    def _refuse_busy(self) -> None:
        sock, _ = self._listener.accept()
        try:
            Connection(sock).send(P.ProtocolError("busy", "a controller is being scored; one at a time").reply())
        except OSError:
            pass
        sock.close()

    # ------------------------------------------------------------------ episodes
    def play(self, env, seed: int, **episode):
        """Play one episode of ``env`` from ``seed`` with the controller; yields ``(obs, reward,
        terminated, truncated, info)`` for the reset (reward None) and after every step.
        ``episode`` (JSON values) is told to the client in the reset reply."""
        loop = env.unwrapped.session.loop
        try:
            yield from self._play(env, seed, episode)
        except ControllerError:
            brake_to_rest(loop)
            self._drop()
            raise
        except OSError as exc:  # the controller stopped taking messages
            brake_to_rest(loop)
            self._drop()
            raise ControllerError("controller_disconnected", f"the controller's connection failed: {exc}") from None

    def _play(self, env, seed: int, episode: dict):
        if self.conn is None:
            raise ControllerError("controller_disconnected", "no controller is connected (accept first)")
        while not self._reset_pending:  # the controller's reset
            try:
                kind = M.message_type(msg := self._next_message(), True)
                if kind == "close":
                    raise ControllerError("controller_disconnected", "the controller closed the connection")
                if kind != "reset":
                    raise P.ProtocolError("out_of_order", f"{kind}: no episode is running: send reset", "type")
                seed_asked, overrides, options = M.parse_reset(msg)
                for name, value in (("seed", seed_asked), ("scenario", overrides), ("options", options)):
                    if value:
                        raise P.ProtocolError("bad_field", f"{name}: the episodes of a scored run are the "
                                              "server's; send reset without it", name)
                self._reset_pending = True
            except P.ProtocolError as exc:
                self.conn.send(exc.reply())
        # an env that cannot reset (the caller records that episode) leaves the controller's
        # reset waiting for the next episode's
        obs, info = env.reset(seed=seed)
        self._reset_pending = False
        self.episodes += 1
        cycle = 0
        self.conn.send(*M.observation_reply(env, obs, cycle, None, False, False, info, self.image_hw,
                                            episode={"seed": seed, "index": self.episodes - 1, **episode}))
        yield obs, None, False, False, info
        while True:
            try:
                kind = M.message_type(msg := self._next_message(), True)
                if kind == "close":
                    raise ControllerError("controller_disconnected", "the controller closed the connection "
                                          "inside an episode")
                if kind != "act":
                    raise P.ProtocolError("out_of_order", f"{kind}: an episode is running: send act", "type")
                asked, action = M.parse_act(msg)
                if asked != cycle:
                    raise P.ProtocolError("out_of_order", f"act must answer cycle {cycle}, got {asked}", "cycle")
            except P.ProtocolError as exc:
                self.conn.send(exc.reply())
                continue
            obs, reward, terminated, truncated, info = env.step(action)
            cycle += 1
            self.conn.send(*M.observation_reply(env, obs, cycle, float(reward), terminated, truncated, info,
                                                self.image_hw))
            yield obs, float(reward), bool(terminated), bool(truncated), info
            if terminated or truncated:
                brake_to_rest(env.unwrapped.session.loop)
                return

    def close(self, wait_s: float = 5.0) -> None:
        """The run is over: the controller's next ``reset`` (or ``close``) within ``wait_s``
        is answered with ``closed``; then the sockets close."""
        if self.conn is not None:
            self.step_timeout_s = wait_s
            try:
                if self._reset_pending or self._next_message().get("type") in ("reset", "close"):
                    self.conn.send({"type": "closed", "reason": "all episodes played", "episodes": self.episodes,
                                    "timing": None, "arm": None})
            except (ControllerError, OSError):
                pass
            self._drop()
        self._listener.close()
