"""Lines over a TCP socket: the size limit, an over-long line skipped up to its newline, and
the raw payload that may follow a header line (the complex image)."""

from __future__ import annotations

import socket

from psvs_sim.remote.protocol import MAX_LINE_BYTES, ProtocolError, encode

RECV_BYTES = 65536


class Connection:
    """One socket's message stream. ``fill()`` reads what has arrived (False at end of
    stream; a socket timeout raises ``TimeoutError``); ``next_line()`` returns the next complete line, None if there is none yet, or a
    :class:`ProtocolError` for a line over ``max_line`` bytes (reported once, the moment the
    limit is passed; the rest of that line is skipped up to its newline)."""

    def __init__(self, sock: socket.socket, max_line: int = MAX_LINE_BYTES):
        self.sock, self.max_line = sock, max_line
        self._buf = bytearray()
        self._skipping = False

    def fill(self) -> bool:
        try:
            data = self.sock.recv(RECV_BYTES)
        except TimeoutError:
            raise TimeoutError(f"nothing arrived within the socket's timeout ({self.sock.gettimeout()} s)") from None
        except OSError:  # reset by the peer, or closed
            return False
        self._buf += data
        return bool(data)

    def next_line(self):
        buf = self._buf
        while True:
            end = buf.find(b"\n")
            if end < 0:
                if self._skipping:
                    buf.clear()
                elif len(buf) > self.max_line:
                    buf.clear()
                    self._skipping = True
                    return _too_long(self.max_line)
                return None
            line = bytes(buf[:end])
            del buf[:end + 1]
            if self._skipping:
                self._skipping = False
                continue
            if len(line) > self.max_line:
                return _too_long(self.max_line)
            return line[:-1] if line.endswith(b"\r") else line

    @property
    def buffered(self) -> bool:
        """Whether bytes have arrived that no line or payload has taken yet."""
        return bool(self._buf)

    def payload(self, n: int) -> bytes:
        """The ``n`` raw bytes after the last line (blocking)."""
        while len(self._buf) < n:
            if not self.fill():
                raise ConnectionError(f"the connection closed inside a payload of {n} bytes")
        data = bytes(self._buf[:n])
        del self._buf[:n]
        return data

    def send(self, msg: dict, payload: bytes = b"") -> None:
        self.sock.sendall(encode(msg) + payload)

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


def _too_long(limit: int) -> ProtocolError:
    return ProtocolError("line_too_long", f"a line may hold at most {limit} bytes before its newline; "
                         "the rest of this line is skipped")
