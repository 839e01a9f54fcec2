"""What ``tune`` maximises, from the rows of a trial's episodes (evaluate's ``episodes.csv``).

| objective | value (maximised) |
| --- | --- |
| ``success-then-time`` (default) | success rate, then a faster median convergence: ``s - t / (T (n + 1))`` |
| ``success`` | success rate ``s`` |
| ``time`` | ``-t``: the median convergence time (s) |
| ``final-error`` | ``-`` the median final position error (mm; an episode that never started counts as :data:`NO_ERROR_MM`) |

``s``: the share of the ``n`` episodes that succeed; ``t``: the median convergence time of
all episodes, an episode that does not converge counting as ``T``, the episode's time limit
(``max_episode_steps`` control cycles). The time term of ``success-then-time`` is below
``1 / (n + 1)``, less than one more success is worth (``1 / n``): success is compared
first, time only between equal success rates.
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.errors import InvalidInputError

OBJECTIVES = ("success-then-time", "success", "time", "final-error")
NO_ERROR_MM = 1000.0


def check_objective(name: str) -> str:
    if name not in OBJECTIVES:
        raise InvalidInputError(f"--objective must be one of {list(OBJECTIVES)}, got {name!r}")
    return name


def objective_value(name: str, rows: list[dict], time_limit_s: float) -> float:
    """The objective ``name`` of the episodes ``rows`` (module docstring)."""
    n = len(rows)
    if n == 0:
        raise InvalidInputError("an objective needs at least one episode")
    success = sum(r["success"] for r in rows) / n
    times = [r["convergence_time_s"] if r["success"] and not math.isnan(r["convergence_time_s"]) else time_limit_s
             for r in rows]
    t = float(np.median(times))
    if name == "success":
        return success
    if name == "time":
        return -t
    if name == "final-error":
        errors = [NO_ERROR_MM if math.isnan(r["final_position_error_mm"]) else r["final_position_error_mm"]
                  for r in rows]
        return -float(np.median(errors))
    return success - min(t, time_limit_s) / (time_limit_s * (n + 1))
