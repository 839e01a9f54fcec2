"""Real servers on 127.0.0.1, port 0, each in a thread of the test process."""

import contextlib
import json
import socket
import threading

import pytest

from psvs_sim.remote import Server


@contextlib.contextmanager
def running(server: Server):
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.stop()
        thread.join(10)


@pytest.fixture(scope="module")
def lockstep_server():
    with running(Server("paradigm1")) as server:
        yield server


def address(server) -> str:
    return f"tcp://127.0.0.1:{server.address[1]}"


class Raw:
    """A bare socket client (of anything with an ``address``), to send what a careful client never would."""

    def __init__(self, server, timeout: float = 300.0):
        self.sock = socket.create_connection(("127.0.0.1", server.address[1]), timeout=timeout)
        self.file = self.sock.makefile("rb")

    def send_bytes(self, data: bytes) -> None:
        self.sock.sendall(data)

    def send(self, msg) -> None:
        self.send_bytes(json.dumps(msg).encode() + b"\n")

    def receive(self) -> dict:
        line = self.file.readline()
        assert line.endswith(b"\n"), f"connection closed: {line!r}"
        return json.loads(line)

    def request(self, msg) -> dict:
        self.send(msg)
        return self.receive()

    def hello(self, **fields) -> dict:
        return self.request({"type": "hello", "protocol": "psvs_sim.remote", "version": 1, **fields})

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def connect(server, **kwargs):
    """A Client with a patient timeout: the first reset after an edit of the package compiles the kernels."""
    from psvs_sim.remote import Client

    return Client(address(server), timeout_s=300.0, **kwargs)
