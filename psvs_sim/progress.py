"""Progress of a long job on stderr: the one reporter of the commands that take a while
(``evaluate``, ``servo``, ``teach``, ``replay``'s planning and run, ``train``, ``tune`` and
the seed papers' experiments; ``tests/test_progress.py`` checks that nothing else below the
CLI prints).

On a terminal it is one line redrawn at most five times a second (label, a bar, the count,
the rate, the time left, and the job's own status text); when stderr is a file or a pipe it
writes a line per tenth of the job only, so that a log stays readable. Events (a target
lost, found again) are lines of their own either way. A disabled reporter writes nothing,
so a caller needs no ``if progress`` of its own.
"""

from __future__ import annotations

import sys
import time

_REDRAW_S = 0.2
_WIDTH = 30


def note(label: str, text: str, enabled: bool = True, stream=None) -> None:
    """One line ``label: text`` on stderr (a finished step's report), unless disabled."""
    if enabled:
        print(f"{label}: {text}", file=sys.stderr if stream is None else stream, flush=True)


class Progress:
    """``total`` steps of a job named ``label``, ``done`` of them already (a resumed run)."""

    def __init__(self, label: str, total: int, done: int = 0, unit: str = "", stream=None, enabled: bool = True):
        self.label, self.total, self.done, self.start_done = label, max(int(total), 0), int(done), int(done)
        self.unit = f" {unit}" if unit else ""
        self.enabled = bool(enabled)
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.enabled and getattr(self.stream, "isatty", lambda: False)()
        self.t0 = self.last = time.monotonic()
        self.shown_tenth = -1
        self.text = ""
        self._drawn = False
        self.show(force=True)

    def update(self, n: int = 1, text: str | None = None) -> None:
        """``n`` more steps done; ``text``: the job's status now (kept until the next one)."""
        self.done += n
        if text is not None:
            self.text = text
        self.show(force=self.done == self.total)

    def note(self, text: str) -> None:
        """An event: a line of its own, under the bar on a terminal."""
        if not self.enabled:
            return
        if self.tty and self._drawn:
            print("\r\033[K", end="", file=self.stream)
        note(self.label, text, stream=self.stream)
        if self.tty:
            self.show(force=True)

    def show(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        tenth = 10 * self.done // max(self.total, 1)
        if self.tty and not force and now - self.last < _REDRAW_S:
            return
        if not self.tty and not force and tenth == self.shown_tenth:
            return
        self.last, self.shown_tenth = now, tenth
        ran, elapsed = self.done - self.start_done, now - self.t0
        rate = ran / elapsed if elapsed > 0 and ran else 0.0
        eta = f", {(self.total - self.done) / rate:.0f} s left" if rate and self.done < self.total else ""
        bar = "#" * (_WIDTH * min(self.done, self.total) // max(self.total, 1))
        text = (f"{self.label} [{bar:<{_WIDTH}}] {self.done}/{self.total}{self.unit}, {rate:.1f}/s{eta}"
                + (f", {self.text}" if self.text else ""))
        if self.tty:
            print("\r\033[K" + text, end="", file=self.stream, flush=True)
            self._drawn = True
        else:
            print(text, file=self.stream, flush=True)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """End the bar's line (a terminal); call once, also on an error."""
        if self.tty and self._drawn:
            print(file=self.stream, flush=True)
            self._drawn = False
