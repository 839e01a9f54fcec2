"""The wire format alone: strict decoding, errors that name the field, the line limit and
the binary payload after its header line."""

import json
import math
import socket

import numpy as np
import pytest

from psvs_sim.remote import protocol as P
from psvs_sim.remote.framing import Connection


def test_encode_decode_round_trip_keeps_every_bit():
    x = [0.1 + 0.2, 1e-300, -2.5e17, math.pi]
    line = P.encode({"type": "act", "cycle": 3, "action": x})
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert P.decode(line[:-1])["action"] == x


def test_encode_writes_null_for_nan_never_nan():
    line = P.encode({"type": "observation", "info": {"e": float("nan"), "v": np.array([1.0, np.inf])}})
    assert json.loads(line) == {"type": "observation", "info": {"e": None, "v": [1.0, None]}}


@pytest.mark.parametrize("value, field", [([1, 2, 3, 4, 5], "action"), ([1, 2, 3, 4, 5, "6"], "action[5]"),
                                          ([1, 2, False, 4, 5, 6], "action[2]"), ([1e308 * 10, 0, 0, 0, 0, 0], "action[0]"),
                                          ([10**400, 0, 0, 0, 0, 0], "action[0]"), ("123456", "action")])
def test_number_list_names_the_bad_entry(value, field):
    with pytest.raises(P.ProtocolError) as err:
        P.number_list(value, "action", 6)
    assert (err.value.code, err.value.field) == ("bad_field", field)


def test_number_list_takes_integers_and_floats():
    assert P.number_list([0, 1, -1, 0.5, 2, 3], "action", 6) == [0.0, 1.0, -1.0, 0.5, 2.0, 3.0]


def _pair(limit=64):
    a, b = socket.socketpair()
    a.settimeout(5)
    b.settimeout(5)
    return Connection(a, max_line=limit), Connection(b, max_line=limit)


def test_a_payload_follows_its_header_line_byte_for_byte():
    tx, rx = _pair(limit=1024)
    img = np.arange(12 * 7, dtype=np.uint8).reshape(7, 12)
    tx.send({"type": "observation", "image": {"bytes": img.size}}, img.tobytes())
    tx.send({"type": "observation", "cycle": 2})
    rx.fill()
    head = P.decode(rx.next_line())
    got = np.frombuffer(rx.payload(head["image"]["bytes"]), np.uint8).reshape(7, 12)
    np.testing.assert_array_equal(got, img)
    while (line := rx.next_line()) is None:
        rx.fill()
    assert P.decode(line) == {"type": "observation", "cycle": 2}


def test_the_line_limit_counts_bytes_without_the_newline():
    tx, rx = _pair(limit=10)
    tx.sock.sendall(b"0123456789\n" + b"01234567890\n" + b"\r\n")
    rx.fill()
    assert rx.next_line() == b"0123456789"
    err = rx.next_line()
    assert isinstance(err, P.ProtocolError) and err.code == "line_too_long"
    assert rx.next_line() == b""  # a bare \r\n is an empty line (which decode refuses)
    assert rx.next_line() is None
