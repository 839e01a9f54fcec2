"""The learning curve: one CSV row per finished training episode, and its plot."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.errors import FileFormatError
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure

COLUMNS = ("timesteps", "episode", "wall_time_s", "return", "length_steps", "success", "lost")
#: Episodes in the moving success rate and mean return of the plot and the progress line.
WINDOW = 20


def read_curve(path) -> list[dict]:
    """The rows of a curve file; a torn last line (a killed run) is dropped, any other bad
    line is a ``FileFormatError`` naming it."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    if not lines or lines[0].strip() != ",".join(COLUMNS):
        raise FileFormatError(f"{path}: the header must be {','.join(COLUMNS)}")
    if not lines[-1].endswith("\n"):
        lines = lines[:-1]
    rows = []
    for n, row in enumerate(csv.reader(lines[1:]), start=2):
        if len(row) != len(COLUMNS):
            raise FileFormatError(f"{path}, line {n}: {len(row)} values, expected {len(COLUMNS)}")
        try:
            values = [int(row[0]), int(row[1]), float(row[2]), float(row[3]), int(row[4]), int(row[5]), int(row[6])]
        except ValueError:
            raise FileFormatError(f"{path}, line {n}: not numbers: {row}") from None
        rows.append(dict(zip(COLUMNS, values)))
    return rows


def write_curve(path, rows: list[dict]) -> Path:
    return atomic_write_csv(path, list(COLUMNS), ([r[c] for c in COLUMNS] for r in rows))


class CurveLog:
    """Appends rows to a curve file as episodes finish (flushed per row: a Ctrl-C or a kill
    loses at most the row being written, which :func:`read_curve` drops)."""

    def __init__(self, path, rows: list[dict]):
        self.rows = list(rows)
        write_curve(path, self.rows)
        self._file = open(path, "a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")

    def append(self, row: dict) -> None:
        self.rows.append(row)
        self._writer.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in (row[c] for c in COLUMNS)])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def moving(values, window: int = WINDOW) -> np.ndarray:
    """The mean of the last ``window`` values at each index (fewer at the start)."""
    v = np.asarray(values, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(v)])
    i = np.arange(1, v.size + 1)
    lo = np.maximum(i - window, 0)
    return (c[i] - c[lo]) / (i - lo)


def recent(rows: list[dict], window: int = WINDOW) -> tuple[float, float]:
    """Success rate and mean return of the last ``window`` episodes (NaN without any)."""
    last = rows[-window:]
    if not last:
        return math.nan, math.nan
    return sum(r["success"] for r in last) / len(last), sum(r["return"] for r in last) / len(last)


def plot_curve(path, rows: list[dict], title: str) -> Path:
    """Episode return and success rate (moving over :data:`WINDOW` episodes) against the
    training steps."""
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax_r, ax_s = fig.subplots(2, 1, sharex=True)
    t = [r["timesteps"] for r in rows]
    ax_r.plot(t, [r["return"] for r in rows], ".", ms=2, color="0.7", label="episode")
    ax_r.plot(t, moving([r["return"] for r in rows]), color="C0", label=f"mean of {WINDOW}")
    ax_r.set_ylabel("return")
    ax_r.legend(loc="lower right")
    ax_s.plot(t, moving([r["success"] for r in rows]), color="C2")
    ax_s.set_ylim(-0.02, 1.02)
    ax_s.set_ylabel(f"success rate ({WINDOW} episodes)")
    ax_s.set_xlabel("training steps")
    ax_r.set_title(title)
    return atomic_write_figure(path, fig)
