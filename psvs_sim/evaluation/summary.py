"""Per-cell figures of an evaluation (a cell: one controller on one variation), and where
each controller breaks along each axis; pure functions of the rows of ``episodes.csv``."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from psvs_sim.evaluation.metrics import convergence_quantiles, wilson_interval

#: A controller "breaks" at the first value of a sweep where its success rate is below this.
BREAK_SUCCESS_RATE = 0.9


def _median(values) -> float:
    a = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    return float(np.median(a)) if a.size else math.nan


def cell_summary(rows: list[dict]) -> dict:
    """Success rate with its Wilson 95 % interval, median and p90 convergence time of the
    converged episodes, median final errors, and the count of each end reason."""
    n = len(rows)
    k = sum(r["success"] for r in rows)
    lo, hi = wilson_interval(k, n)
    med, p90 = convergence_quantiles([r["convergence_time_s"] for r in rows])
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n,
        "success_rate_wilson95": [lo, hi],
        "convergence_time_median_s": med,
        "convergence_time_p90_s": p90,
        "final_position_error_median_mm": _median(r["final_position_error_mm"] for r in rows),
        "final_orientation_error_median_deg": _median(r["final_orientation_error_deg"] for r in rows),
        "end_reasons": dict(sorted(Counter(r["end_reason"] for r in rows).items())),
    }


def summarize(rows: list[dict], controllers: list[str], variations) -> list[dict]:
    """One record per cell with episodes, in the canonical order (controller, variation);
    ``variations`` are the suite's (:class:`~psvs_sim.evaluation.suite.Variation`)."""
    by_cell: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        by_cell.setdefault((r["controller"], r["variation"]), []).append(r)
    cells = []
    for c in controllers:
        for v in variations:
            cell = by_cell.get((c, v.name))
            if cell:
                cells.append({"controller": c, "variation": v.name, "axis": v.axis, "sweep_value": v.value,
                              **cell_summary(cell)})
    return cells


def breakpoints(cells: list[dict], controllers: list[str], axes: list[str]) -> dict:
    """``{controller: {axis: value}}``: the first sweep value (in the suite's increasing order)
    whose success rate is below :data:`BREAK_SUCCESS_RATE`, None where it never drops."""
    out = {}
    for c in controllers:
        out[c] = {}
        for axis in axes:
            along = [x for x in cells if x["controller"] == c and x["axis"] == axis]
            out[c][axis] = next((x["sweep_value"] for x in along if x["success_rate"] < BREAK_SUCCESS_RATE), None)
    return out


def jsonable(value):
    """NaN as JSON null (JSON has no NaN), through lists and dicts."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value
