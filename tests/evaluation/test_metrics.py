import math

import numpy as np
import pytest
from scipy.stats import binomtest

from psvs_sim.errors import InvalidInputError
from psvs_sim.evaluation.metrics import (Z_95, convergence_quantiles, convergence_time, overshoot, path_length,
                                         time_without_tracking, wilson_interval)


@pytest.mark.parametrize("k, n, lo, hi", [
    # Newcombe (1998), Statistics in Medicine 17:857-872, Table II, method 3 (Wilson score)
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_the_published_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_interval_against_scipy_and_its_limits():
    for k, n in ((0, 1), (3, 7), (500, 1000), (999, 1000), (1000, 1000)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)
    assert wilson_interval(0, 50)[0] == 0.0 and wilson_interval(50, 50)[1] == 1.0
    # at k = n the lower end is n / (n + z^2) (closed form)
    assert wilson_interval(50, 50)[0] == pytest.approx(50 / (50 + Z_95**2), rel=1e-12)
    assert Z_95 == pytest.approx(1.959963984540054, abs=1e-15)
    for bad in ((1, 0), (5, 4), (-1, 3), (1.5, 3), (True, 3)):
        with pytest.raises(InvalidInputError):
            wilson_interval(*bad)


def test_convergence_time_is_the_entry_into_the_final_stretch_inside_both_tolerances():
    t = np.arange(1, 9) * 0.028
    pos = np.array([5, 3, 0.9, 0.8, 1.2, 0.7, 0.5, 0.4]) * 1e-3
    rot = np.full(8, 0.001)
    # inside at steps 2, 3, out at 4, inside from step 5 to the end: converged at t[5]
    assert convergence_time(t, pos, rot, 1e-3, 0.0087) == pytest.approx(t[5])
    rot[6] = 0.01  # orientation outside at step 6: the final stretch starts at step 7
    assert convergence_time(t, pos, rot, 1e-3, 0.0087) == pytest.approx(t[7])
    assert math.isnan(convergence_time(t, pos[::-1], np.full(8, 0.001), 1e-3, 0.0087))  # ends outside
    assert convergence_time(t, np.zeros(8), np.zeros(8), 1e-3, 0.0087) == t[0]  # inside from the start
    with pytest.raises(InvalidInputError, match="position_error"):
        convergence_time(t, pos[:3], rot, 1e-3, 0.0087)


def test_convergence_quantiles_leave_out_the_episodes_that_did_not_converge():
    times = [np.nan, *range(1, 11), np.nan]
    # 1..10: median 5.5; p90 at rank 0.9 * 9 = 8.1 -> 9 + 0.1 * (10 - 9) = 9.1 (linear between order statistics)
    assert convergence_quantiles(times) == pytest.approx((5.5, 9.1))
    assert all(math.isnan(x) for x in convergence_quantiles([np.nan, np.nan]))
    with pytest.raises(InvalidInputError):
        convergence_quantiles([1.0, np.inf])


def test_overshoot_of_an_underdamped_response_is_the_closed_form():
    # x'' + 2 zeta w x' + w^2 x = 0 from x0 at rest: the first peak past zero is
    # x0 exp(-zeta pi / sqrt(1 - zeta^2)) (the classical percent overshoot).
    x0, w, zeta = 0.05, 2.0, 0.3
    wd = w * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 10.0, 200001)
    x = x0 * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    expect = x0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert overshoot(x) == pytest.approx(expect, rel=1e-9)  # sampled at 50 us: the peak is flat to 1e-9
    u = np.array([2.0, -1.0, 2.0]) / 3.0  # the same along a 3-D direction, plus motion across it
    e = np.outer(x, u) + np.outer(0.01 * np.sin(t), [1.0, 2.0, 0.0])
    assert overshoot(e) == pytest.approx(expect, rel=1e-3)
    assert overshoot(x0 * np.exp(-t)) == 0.0  # a monotone approach does not overshoot
    assert overshoot(np.zeros((5, 3))) == 0.0


def test_path_length_of_a_regular_polygon_is_its_perimeter():
    r, n = 0.07, 36
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    p = np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n + 1, 0.4)])
    assert path_length(p) == pytest.approx(2 * n * r * math.sin(math.pi / n), rel=1e-12)
    assert path_length(p[:1]) == 0.0
    with pytest.raises(InvalidInputError):
        path_length(np.zeros((4, 2)))


def test_time_without_tracking_total_and_longest_stretch():
    tracked = np.array([1, 0, 0, 1, 0, 0, 0, 1, 0], dtype=bool)
    total, longest = time_without_tracking(tracked, 0.028)
    assert total == pytest.approx(6 * 0.028) and longest == pytest.approx(3 * 0.028)
    assert time_without_tracking(np.ones(5, bool), 0.028) == (0.0, 0.0)
    assert time_without_tracking([0, 0], 0.5) == (1.0, 1.0)
    with pytest.raises(InvalidInputError):
        time_without_tracking([0.5, 1.0], 0.028)
