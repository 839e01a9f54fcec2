"""``episodes.csv``: one row per episode, written so that no result is ever half-written.

Each value has a fixed format (:data:`FORMATS`), so the same episodes give the same bytes
whichever process, engine or machine ran them. While a run goes on, every finished episode
is appended as one whole line with a single ``write`` to a file opened for appending (a
Ctrl-C or a crash leaves whole lines, and a torn last line, should the machine fail, is
dropped when the file is read); when the run ends the file is rewritten atomically in the
canonical order (controller as given, variation as in the suite, seed).

Columns: the episode's key (``controller``, ``variation``, ``axis``, ``sweep_value`` in the
axis's unit, ``seed``), then what it measured (:mod:`psvs_sim.evaluation.episode`):
``success`` (0/1), ``end_reason``, ``steps`` (control cycles), ``sim_time_s``,
``convergence_time_s`` (``nan`` if it did not converge), the final true errors, the camera's
start distance from its goal, ``overshoot_mm`` past the goal along the approach,
``path_length_mm`` and ``path_ratio`` (path length over start distance), the peak joint
velocity and acceleration as ratios of the limits, the total and longest time without
tracking, the frames dropped, and ``detail`` (a failed controller's message).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from psvs_sim.errors import FileFormatError
from psvs_sim.fileio import atomic_write_text

KEY = ("controller", "variation", "axis", "sweep_value", "seed")
FORMATS = {
    "controller": "s", "variation": "s", "axis": "s", "sweep_value": "g", "seed": "d",
    "success": "d", "end_reason": "s", "steps": "d", "sim_time_s": ".3f", "convergence_time_s": ".3f",
    "final_position_error_mm": ".4f", "final_orientation_error_deg": ".4f", "start_distance_mm": ".3f",
    "overshoot_mm": ".4f", "path_length_mm": ".3f", "path_ratio": ".5f", "peak_velocity_ratio": ".5f",
    "peak_acceleration_ratio": ".5f", "time_without_tracking_s": ".3f", "longest_without_tracking_s": ".3f",
    "frames_dropped": "d", "detail": "s",
}
COLUMNS = tuple(FORMATS)
MEASURED = COLUMNS[len(KEY):]


def format_row(row: dict) -> str:
    """One CSV line (with its newline) of a row holding every column."""
    cells = []
    for name, fmt in FORMATS.items():
        v = row[name]
        if fmt == "s":
            cells.append(" ".join(str(v).split()))  # one line, whatever the message
        elif fmt == "d":
            cells.append(str(int(v)))
        else:
            v = float(v)
            cells.append("nan" if math.isnan(v) else format(v, fmt))
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def _parse(name: str, text: str, where: str):
    fmt = FORMATS[name]
    try:
        return text if fmt == "s" else int(text) if fmt == "d" else float(text)
    except ValueError:
        raise FileFormatError(f"{where}: column {name!r} holds {text!r}, not a number") from None


def read_rows(path) -> list[dict]:
    """The rows of an episodes file, validated; a torn last line (no newline) is left out."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    lines = list(csv.reader(io.StringIO(text)))
    if not lines or tuple(lines[0]) != COLUMNS:
        raise FileFormatError(f"{path}: the header must be {','.join(COLUMNS)}")
    rows = []
    for i, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(COLUMNS):
            raise FileFormatError(f"{path}: line {i} has {len(cells)} values, expected {len(COLUMNS)}")
        rows.append({n: _parse(n, c, f"{path}: line {i}") for n, c in zip(COLUMNS, cells)})
    return rows


def header() -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(COLUMNS)
    return buf.getvalue()


def write_rows(path, rows) -> Path:
    """Write the whole file atomically (the header, then ``rows`` in the order given)."""
    return atomic_write_text(path, header() + "".join(format_row(r) for r in rows))


class EpisodeLog:
    """Appends finished episodes to an episodes file, one whole line per ``write``."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.exists():
            write_rows(self.path, [])
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def append(self, row: dict) -> None:
        data = format_row(row).encode("utf-8")
        while data:  # a regular file takes the line in one write; the loop only guards the rule
            data = data[os.write(self._fd, data):]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
