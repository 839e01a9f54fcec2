"""The human side of an evaluation: ``report.md`` (the controllers side by side) and the plots
(success against each sweep axis, one curve per controller; convergence-time CDFs)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.evaluation.suite import AXES
from psvs_sim.evaluation.summary import BREAK_SUCCESS_RATE
from psvs_sim.fileio import atomic_write_figure, atomic_write_text


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


def _num(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def report_markdown(suite, controllers: list[str], cells: list[dict], breaks: dict, episodes: int,
                    command: str, plots: list[str]) -> str:
    """``report.md``: where each controller breaks, then success, convergence and final error
    per variation with the controllers side by side."""
    by = {(c["controller"], c["variation"]): c for c in cells}
    head = "| " + " | ".join(["variation", *(f"`{c}`" for c in controllers)]) + " |"
    rule = "|" + " --- |" * (len(controllers) + 1)
    lines = [f"# Evaluation: suite `{suite.name}`", "", suite.description, "",
             f"{len(suite.variations)} variations x {episodes} seeded episodes (seeds {suite.seed}.."
             f"{suite.seed + episodes - 1}, the same for every variation and controller), at most "
             f"{suite.max_episode_steps} steps each, on `psvs_sim/Servo-v1` over the scenario `{suite.base.name}`.", "",
             "Repeat it with:", "", "```", command, "```", "",
             f"## Where each controller breaks (first sweep value with success below {_pct(BREAK_SUCCESS_RATE)} %)", "",
             "| " + " | ".join(["axis", *(f"`{c}`" for c in controllers)]) + " |", rule]
    for axis in suite.axes:
        last = max(v.value for v in suite.variations if v.axis == axis)
        lines.append("| " + " | ".join([f"`{axis}`", *(f"{breaks[c][axis]:g}" if breaks[c][axis] is not None
                                                        else f"holds to {last:g}" for c in controllers)]) + " |")
    lines += ["", "## Success rate, % (Wilson 95 % interval)", "", head, rule]
    for v in suite.variations:
        row = [f"`{v.name}`"]
        for c in controllers:
            x = by.get((c, v.name))
            row.append("-" if x is None else f"{_pct(x['success_rate'])} [{_pct(x['success_rate_wilson95'][0])}, "
                       f"{_pct(x['success_rate_wilson95'][1])}]")
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## Convergence time median / p90 (s) and median final position error (mm)", "", head, rule]
    for v in suite.variations:
        row = [f"`{v.name}`"]
        for c in controllers:
            x = by.get((c, v.name))
            row.append("-" if x is None else f"{_num(x['convergence_time_median_s'], '.2f')} / "
                       f"{_num(x['convergence_time_p90_s'], '.2f')}; {_num(x['final_position_error_median_mm'], '.3f')}")
        lines.append("| " + " | ".join(row) + " |")
    failures = sorted({r for x in cells for r in x["end_reasons"] if r != "success"})
    if failures:
        lines += ["", "## How the other episodes ended", "", "| " + " | ".join(["controller", *failures]) + " |",
                  "|" + " --- |" * (len(failures) + 1)]
        for c in controllers:
            counts = [sum(x["end_reasons"].get(r, 0) for x in cells if x["controller"] == c) for r in failures]
            lines.append("| " + " | ".join([f"`{c}`", *map(str, counts)]) + " |")
    lines += ["", "## Plots", "", *(f"![{p}]({p})" for p in plots), ""]
    return "\n".join(lines)


#: Line styles and markers per controller: curves that coincide (two controllers failing alike)
#: stay visible one over the other.
_STYLES = (("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"))


def _style(i: int) -> dict:
    line, marker = _STYLES[i % len(_STYLES)]
    return {"ls": line, "marker": marker}


def _figure():
    fig = Figure(figsize=(6.4, 4.0))
    return fig, fig.add_subplot(1, 1, 1)


def plot_success(path, axis: str, description: str, controllers: list[str], cells: list[dict]) -> Path:
    """Success rate against one sweep axis, one curve per controller, Wilson 95 % bars."""
    fig, ax = _figure()
    for i, c in enumerate(controllers):
        along = [x for x in cells if x["controller"] == c and x["axis"] == axis]
        if not along:
            continue
        v = np.array([x["sweep_value"] for x in along])
        p = np.array([x["success_rate"] for x in along])
        ci = np.array([x["success_rate_wilson95"] for x in along])
        ax.errorbar(v, 100 * p, yerr=100 * np.abs(ci.T - p), capsize=3, label=c, mfc="none", **_style(i))
    ax.axhline(100 * BREAK_SUCCESS_RATE, color="0.6", lw=0.8, ls="--")
    ax.set(xlabel=axis, ylabel="success, %", ylim=(-3, 103), title=description)
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return atomic_write_figure(path, fig)


def plot_convergence_cdf(path, controllers: list[str], rows: list[dict]) -> Path:
    """The fraction of all of a controller's episodes converged by each time (an episode that
    never converged keeps the curve below 1)."""
    fig, ax = _figure()
    for i, c in enumerate(controllers):
        t = np.array([r["convergence_time_s"] for r in rows if r["controller"] == c], dtype=float)
        if not t.size:
            continue
        done = np.sort(t[~np.isnan(t)])
        ax.step(np.concatenate([[0.0], done]), np.arange(done.size + 1) / t.size, where="post", label=c,
                ls=_style(i)["ls"])
    ax.set(xlabel="convergence time, s", ylabel="fraction of episodes converged", ylim=(0, 1.02),
           title="convergence-time CDF over all variations")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return atomic_write_figure(path, fig)


def write_report(out: Path, suite, controllers: list[str], rows: list[dict], cells: list[dict], breaks: dict,
                 episodes: int, command: str) -> list[Path]:
    """The plots and ``report.md`` in ``out``; returns their paths."""
    paths = [plot_success(out / f"success_{axis}.png", axis, AXES[axis].description, controllers, cells)
             for axis in suite.axes]
    paths.append(plot_convergence_cdf(out / "convergence_cdf.png", controllers, rows))
    text = report_markdown(suite, controllers, cells, breaks, episodes, command, [p.name for p in paths])
    paths.append(atomic_write_text(out / "report.md", text))
    return paths
