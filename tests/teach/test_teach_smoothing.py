"""The linear-time smoothing spline against SciPy's make_smoothing_spline and a dense GCV."""

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline

from psvs_sim.errors import InvalidInputError
from psvs_sim.teach.smoothing import SmoothingProblem, smoothing_spline


def _data(n=60, seed=0):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.5, 1.5, n))  # uneven steps
    y = np.column_stack([np.sin(x / 5), np.cos(x / 7)]) + rng.normal(0, 0.1, (n, 2))
    return x, y


@pytest.mark.parametrize("lam", [1e-9, 1e-3, 1.0, 1e3])
def test_the_spline_is_scipys_at_a_given_weight(lam):
    x, y = _data()
    ours = smoothing_spline(x, y, lam=lam)
    ref = make_smoothing_spline(x, y, lam=lam)
    xx = np.linspace(x[0], x[-1], 997)
    for nu in range(4):
        scale = np.max(np.abs(ref(xx, nu)))
        # measured at most 1.5e-12 of the derivative's range (lam = 1e3, nu = 3; SciPy's own
        # error grows with lam: test_teach_resample.py)
        assert np.max(np.abs(ours(xx, nu) - ref(xx, nu))) <= 4e-12 * scale, nu


def test_gcv_is_the_criterion_of_the_dense_influence_matrix():
    x, y = _data(40)
    y = y[:, 0]
    prob = SmoothingProblem(x)
    n = len(x)
    for lam in (1e-2, 1.0, 30.0):
        # The influence matrix column by column: SciPy's fit of each unit vector.
        A = np.column_stack([make_smoothing_spline(x, e, lam=lam)(x) for e in np.eye(n)])
        ref = np.mean((y - A @ y) ** 2) / (1 - np.trace(A) / n) ** 2
        assert prob.gcv(lam, y) == pytest.approx(ref, rel=2e-13)  # measured 6.7e-14


def test_the_gcv_weight_gives_scipys_spline_within_its_search_tolerance():
    x, y = _data(200, seed=1)
    xx = np.linspace(x[0], x[-1], 997)
    ours, ref = smoothing_spline(x, y), make_smoothing_spline(x, y[:, 0])
    # Both search lam with minimize_scalar to 1e-5; the fits differ by what that allows.
    assert np.max(np.abs(ours(xx)[:, 0] - ref(xx))) < 4e-10  # measured 1.4e-10 (values of order 1)
    assert np.max(np.abs(ours(xx)[:, 1] - make_smoothing_spline(x, y[:, 1])(xx))) < 1e-7  # measured 3.4e-8


def test_the_cost_is_linear():
    """A fit of 10x the samples builds no n x n matrix: 10x the memory at most."""
    import tracemalloc

    peaks = []
    for n in (2000, 20000):
        x = np.arange(n) * 0.07
        y = np.sin(x)
        tracemalloc.start()
        smoothing_spline(x, y)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 12 * peaks[0]


@pytest.mark.parametrize("x,y,lam,match", [
    (np.arange(4.0), np.zeros(4), 1.0, "at least 5"),
    (np.array([0.0, 1.0, 1.0, 2.0, 3.0]), np.zeros(5), 1.0, "strictly increasing"),
    (np.arange(6.0), np.zeros(5), 1.0, "shape"),
    (np.arange(6.0), np.array([0, 1, 2, np.nan, 4, 5.0]), 1.0, "finite"),
    (np.arange(6.0), np.zeros(6), -1.0, ">= 0"),
])
def test_bad_input_is_refused_clearly(x, y, lam, match):
    with pytest.raises(InvalidInputError, match=match):
        smoothing_spline(x, y, lam=lam)
