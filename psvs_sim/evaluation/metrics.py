"""Episode and cell metrics of a controller evaluation, as pure functions of per-step arrays.

Per episode (one row of ``episodes.csv``): :func:`convergence_time`, :func:`overshoot`,
:func:`path_length`, :func:`time_without_tracking`. Per cell of episodes (``summary.json``):
:func:`wilson_interval` of the success rate, :func:`convergence_quantiles`. SI units: the
results are in the units of the inputs (m, rad, s).
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import finite_array, positive

#: The two-sided 95 % quantile of the standard normal, Phi^-1(0.975).
Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson's score interval (Wilson 1927) of a success rate ``successes / n``:

        (p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)

    It stays inside [0, 1] and is not degenerate at 0 or n successes (unlike the Wald
    interval); ``z`` = 1.96 gives the 95 % interval.
    """
    if isinstance(successes, bool) or isinstance(n, bool) or int(successes) != successes or int(n) != n:
        raise InvalidInputError(f"successes and n must be integers, got {successes!r} and {n!r}")
    k, n = int(successes), int(n)
    if n < 1 or not 0 <= k <= n:
        raise InvalidInputError(f"need n >= 1 episodes and 0 <= successes <= n, got {k} of {n}")
    z = positive(z, "z")
    p, z2 = k / n, z * z
    centre = p + z2 / (2 * n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n))
    d = 1.0 + z2 / n
    # k = 0 (k = n) puts the lower (upper) end at 0 (1) exactly, which rounding would miss.
    return (0.0 if k == 0 else (centre - half) / d), (1.0 if k == n else (centre + half) / d)


def convergence_time(t, position_error, orientation_error, tol_position: float, tol_orientation: float) -> float:
    """The time ``t[k]`` of the first step from which both errors stay below their tolerances
    to the end of the episode; NaN when the last step is outside (not converged).

    ``t`` (n,) step times, ``position_error`` / ``orientation_error`` (n,) at those times
    (m and rad, with the tolerances in the same units). The same rule as the servo run's
    ``convergence_time_s``.
    """
    t = finite_array(t, "t", (None,))
    pos = finite_array(position_error, "position_error", t.shape)
    rot = finite_array(orientation_error, "orientation_error", t.shape)
    if t.size == 0:
        raise InvalidInputError("convergence_time needs at least one step")
    outside = ~((pos < positive(tol_position, "tol_position")) & (rot < positive(tol_orientation, "tol_orientation")))
    if outside[-1]:
        return float("nan")
    last_out = np.flatnonzero(outside)
    return float(t[last_out[-1] + 1] if last_out.size else t[0])


def convergence_quantiles(times) -> tuple[float, float]:
    """Median and 90th percentile (linear interpolation between order statistics, NumPy's
    default) of the convergence times of the converged episodes (NaN entries, the others,
    are left out); (NaN, NaN) when none converged."""
    a = np.asarray(times, dtype=float)
    if a.ndim != 1 or np.isinf(a).any():
        raise InvalidInputError(f"times must be a 1-D array of finite times or NaN, got shape {a.shape}")
    a = a[~np.isnan(a)]
    if a.size == 0:
        return float("nan"), float("nan")
    return float(np.median(a)), float(np.percentile(a, 90.0))


def overshoot(errors) -> float:
    """How far the error went past zero along its initial direction: ``max(0, max_k -e_k . u0)``
    with ``u0 = e_0 / |e_0|``, for error vectors ``errors`` (n, d) (e.g. the camera's
    translation from its goal, ``c*t_c``, or ``theta*u``); 0 for a start at the goal.

    For a 1-D error it is the classical overshoot of a step response (the peak beyond the
    set point), in the error's units.
    """
    e = finite_array(errors, "errors")
    if e.ndim == 1:
        e = e[:, None]
    if e.ndim != 2 or e.shape[0] == 0:
        raise InvalidInputError(f"errors must have shape (n,) or (n, d) with n >= 1, got {np.shape(errors)}")
    n0 = float(np.linalg.norm(e[0]))
    if n0 == 0.0:
        return 0.0
    return max(0.0, float(-(e @ (e[0] / n0)).min()))


def path_length(positions) -> float:
    """Length of the polyline through the positions (n, 3) (e.g. the camera's, m)."""
    p = finite_array(positions, "positions", (None, 3))
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def time_without_tracking(tracked, dt: float) -> tuple[float, float]:
    """Total and longest uninterrupted time without tracking, from per-step flags ``tracked``
    (n,) of steps of ``dt`` seconds each: (``dt`` x untracked steps, ``dt`` x longest run)."""
    flags = np.asarray(tracked)
    if flags.ndim != 1 or not np.isin(flags, (0, 1)).all():
        raise InvalidInputError(f"tracked must be a 1-D array of booleans (or 0/1), got {flags!r}")
    dt = positive(dt, "dt")
    lost = ~flags.astype(bool)
    # run lengths of the untracked stretches from the edges of the padded flag sequence
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(np.int8), [0]])))
    longest = int((edges[1::2] - edges[0::2]).max()) if edges.size else 0
    return dt * int(lost.sum()), dt * longest
