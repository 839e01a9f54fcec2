"""The Python client of ``psvs_sim.remote`` v1 (docs/remote-protocol.md).

>>> c = Client(("127.0.0.1", port))          # or Client("tcp://127.0.0.1:PORT")
>>> obs = c.reset(seed=0)                     # an observation message (a dict)
>>> obs = c.act(obs["cycle"], [0.1, 0, 0, 0, 0, 0])   # lockstep: the next observation
>>> c.close()["timing"]                       # the server's figures of this connection

In realtime mode the server sends an observation every control cycle unasked: call
:meth:`receive` (or :meth:`newest`, which skips the ones already overtaken) and answer with
:meth:`send_act` before the cycle's deadline.
"""

from __future__ import annotations

import math
import select
import socket

import numpy as np

from psvs_sim.errors import InvalidInputError, PsvsSimError
from psvs_sim.remote import protocol as P
from psvs_sim.remote.framing import Connection


class RemoteError(PsvsSimError):
    """An ``error`` reply of the server: ``code`` and the ``field`` it names."""

    def __init__(self, reply: dict):
        super().__init__(f"server: {reply.get('code')}: {reply.get('message')}")
        self.code, self.field, self.reply = reply.get("code"), reply.get("field"), reply


def parse_address(address, *, listening: bool = False) -> tuple[str, int]:
    """``"tcp://HOST:PORT"``, ``"HOST:PORT"`` or ``(host, port)`` -> ``(host, port)``; an
    address to listen on (``listening``) may give port 0, a free port."""
    if isinstance(address, tuple) and len(address) == 2:
        host, port = address
    elif isinstance(address, str):
        text = address[len("tcp://"):] if address.startswith("tcp://") else address
        host, sep, port = text.rpartition(":")
        host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
        if not sep or not host:
            raise InvalidInputError(f"a server address is tcp://HOST:PORT, got {address!r}")
    else:
        raise InvalidInputError(f"a server address is tcp://HOST:PORT or (host, port), got {address!r}")
    try:
        port = int(port)
    except (TypeError, ValueError):
        raise InvalidInputError(f"the port of {address!r} must be an integer") from None
    low = 0 if listening else 1
    if not low <= port < 65536:
        raise InvalidInputError(f"the port of {address!r} must be in {low}..65535")
    return str(host), port


class Client:
    """A connection to a ``psvs-sim serve`` server, greeted: :attr:`hello` is its reply
    (mode, control cycle, scenario, action and observation layout). ``action_mode``:
    ``"twist"`` or ``"joint"``; ``image``: receive the complex image with every observation
    (a scenario whose sensor renders); ``timeout_s``: how long to wait for any reply."""

    def __init__(self, address, *, token: str | None = None, action_mode: str = "twist", image: bool = False,
                 timeout_s: float = 60.0):
        host, port = parse_address(address)
        try:
            sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            raise InvalidInputError(f"cannot connect to tcp://{host}:{port}: {exc.strerror or exc}") from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.conn = Connection(sock)
        hello = {"type": "hello", "protocol": P.PROTOCOL, "version": P.VERSION, "action_mode": action_mode,
                 "image": bool(image)}
        if token is not None:
            hello["token"] = token
        try:
            self.hello = self.request(hello)
        except BaseException:
            self.conn.close()
            raise

    # ------------------------------------------------------------------ messages
    def send(self, msg: dict) -> None:
        self.conn.send(msg)

    def receive(self) -> dict:
        """The next message; an ``error`` reply raises :class:`RemoteError`. An observation's
        image arrives as ``msg["image"]["pixels"]``, a (height, width) uint8 array."""
        while True:
            line = self.conn.next_line()
            if isinstance(line, P.ProtocolError):
                raise InvalidInputError(f"the server sent a line over {self.conn.max_line} bytes")
            if line is not None:
                break
            if not self.conn.fill():
                raise ConnectionError("the server closed the connection")
        msg = P.decode(line)
        if msg["type"] == "error":
            raise RemoteError(msg)
        image = msg.get("image")
        if isinstance(image, dict) and "bytes" in image:
            data = self.conn.payload(int(image["bytes"]))
            image["pixels"] = np.frombuffer(data, np.uint8).reshape(image["height_px"], image["width_px"])
        return msg

    def request(self, msg: dict) -> dict:
        self.send(msg)
        return self.receive()

    def pending(self) -> bool:
        """Whether a message (or part of one) has arrived and not been read."""
        return self.conn.buffered or bool(select.select([self.conn.sock], [], [], 0)[0])

    def newest(self) -> dict:
        """Realtime: the newest observation, skipping those a newer one has overtaken."""
        msg = self.receive()
        while self.pending():
            msg = self.receive()
        return msg

    # ------------------------------------------------------------------ protocol
    def reset(self, seed: int | None = None, scenario: dict | None = None, options: dict | None = None) -> dict:
        """Start an episode; returns its first observation (``cycle`` 0, with ``episode``), or
        the ``closed`` message of a scored run whose episodes are all played. Observations
        of the previous episode still on their way (realtime) are skipped."""
        msg = {"type": "reset"} if seed is None else {"type": "reset", "seed": int(seed)}
        if scenario:
            msg["scenario"] = scenario
        if options:
            msg["options"] = _plain(options)
        reply = self.request(msg)
        while reply["type"] == "observation" and "episode" not in reply:
            reply = self.receive()
        return reply

    def send_act(self, cycle: int, action) -> None:
        """Command cycle ``cycle``; a non-finite action is sent as a brake (``null``)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        self.send({"type": "act", "cycle": int(cycle),
                   "action": None if not np.isfinite(a).all() else [float(x) for x in a]})

    def act(self, cycle: int, action) -> dict:
        """Lockstep: command cycle ``cycle`` and return the next observation."""
        self.send_act(cycle, action)
        return self.receive()

    def close(self) -> dict | None:
        """End the connection; returns the server's ``closed`` reply (None if it is gone)."""
        try:
            reply = self.request({"type": "close"})
            while reply["type"] != "closed":  # realtime: observations sent before the close was read
                reply = self.receive()
            return reply
        except (OSError, ConnectionError):
            return None
        finally:
            self.conn.close()


def _plain(value):
    """Options as JSON values (arrays as lists, NaN refused here rather than by the server)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        if not math.isfinite(value):
            raise InvalidInputError("reset options must be finite numbers")
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value
