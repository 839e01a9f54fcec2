"""The compiled correspondence kernels against independent truths: the candidate pairs
against a per-pair loop over the public optics (reconstruct, pinhole reprojection, a
finite-difference Jacobian), the counters against hand-derived bins, the triple
enumeration, ranking and greedy pairing against plain-Python versions of their rules."""

from itertools import combinations

import numpy as np
import pytest
from led_scenes import random_pose

from psvs_sim.optics import PSVSConfig, project_pinhole, reconstruct
from psvs_sim.perception import correspondence as corr
from psvs_sim.perception import stereo
from psvs_sim.perception.correspondence import MatchSettings, candidate_pairs


def brute_force_candidates(cfg, c, sig, s: MatchSettings):
    """Step 1 of the module docstring, one pair at a time through the public optics."""
    d_min, d_max = stereo.disparity_range(cfg, s.z_min_m, s.z_max_m)
    out = []
    for i in range(len(c)):
        for j in range(len(c)):
            if i == j or not np.isfinite(c[[i, j]]).all():
                continue
            d = c[i, 0] - c[j, 0]
            tol = s.epipolar_tol_px + s.k_sigma * np.hypot(sig[i], sig[j])
            if not (0.8 * d_min < d < 1.25 * d_max and abs(c[i, 1] - c[j, 1]) < tol + 0.02 * d_max):
                continue
            P = reconstruct(cfg, c[i], c[j])[0]
            uv = project_pinhole(cfg, P).uv[:, 0]  # the pair's epipolar residual: distance from the reprojections
            resid = max(np.hypot(*(uv[0] - c[i])), np.hypot(*(uv[1] - c[j])))
            if resid <= tol and s.z_min_m < P[2] < s.z_max_m:
                h = 1e-4  # central differences of reconstruct for the covariance
                J = np.empty((3, 4))
                for k in range(4):
                    e = np.zeros(4)
                    e[k] = h
                    J[:, k] = (reconstruct(cfg, c[i] + e[:2], c[j] + e[2:])[0] - reconstruct(cfg, c[i] - e[:2], c[j] - e[2:])[0]) / (2 * h)
                var = np.array([sig[i], sig[i], sig[j], sig[j]]) ** 2
                out.append((i, j, d, P, J @ np.diag(var) @ J.T, resid))
    return out


@pytest.mark.parametrize("case", [1, 2])
def test_candidate_pairs_equal_a_per_pair_loop(case):
    cfg = PSVSConfig(case=case)
    rng = np.random.default_rng(7 + case)
    s = MatchSettings()
    n_total = 0
    for trial in range(6):
        _, uv = random_pose(rng, cfg, z_range=(0.3, 1.4))
        c = uv.reshape(-1, 2) + rng.normal(0, 0.3, (6, 2))
        # clutter on the LEDs' rows (many pairs pass the prefilter), one off them, one unseen LED
        rows = c[rng.integers(6, size=4)] + np.column_stack([rng.uniform(-80, 80, 4), rng.normal(0, 0.5, 4)])
        c = np.vstack([c, rows, [[320.0, 10.0], [np.nan, np.nan]]])
        sig = rng.uniform(0.02, 0.6, len(c))
        ii, jj, d, P, cov, resid = candidate_pairs(cfg, c, sig, s)
        want = brute_force_candidates(cfg, c, sig, s)
        assert [(int(i), int(j)) for i, j in zip(ii, jj)] == [(w[0], w[1]) for w in want]
        n_total += len(want)
        for k, (_, _, dw, Pw, covw, rw) in enumerate(want):
            assert d[k] == dw
            assert np.abs(P[k] - Pw).max() < 1e-12
            assert resid[k] == pytest.approx(rw, abs=1e-9)
            assert np.abs(cov[k] - covw).max() <= 1e-6 * np.abs(covw).max()
            assert np.array_equal(cov[k], cov[k].T) or np.abs(cov[k] - cov[k].T).max() <= 1e-15 * np.abs(cov[k]).max()
    assert n_total > 30  # the scenes exercise the kernel


def test_candidate_pairs_of_nothing_and_of_nan():
    cfg = PSVSConfig()
    for c in (np.zeros((0, 2)), np.array([[300.0, 200.0]]), np.full((4, 2), np.nan)):
        ii, jj, d, P, cov, resid = candidate_pairs(cfg, c, 0.1)
        assert ii.size == jj.size == d.size == resid.size == 0 and P.shape == (0, 3) and cov.shape == (0, 3, 3)


def test_disparity_counters_hand_derived():
    # bins of 2 px: 5, 5, 6, 15, 7 -> populations (own and neighbouring bins) 3, 3, 4, 1, 2
    pop, mode = corr._disparity_counters(np.array([10.1, 10.9, 12.5, 30.0, 14.2]), 2.0)
    assert pop.tolist() == [3, 3, 4, 1, 2]
    assert mode == 13.0  # bin 6's centre
    # a tie between bins 5 and 20 (populations 2): the lower median of the tied candidates' bins
    pop, mode = corr._disparity_counters(np.array([10.5, 11.0, 40.2, 41.0]), 2.0)
    assert pop.tolist() == [2, 2, 2, 2] and mode == 11.0
    assert corr._disparity_counters(np.zeros(0), 2.0)[1] is None


def test_triples_ranking_and_greedy_pairs_follow_their_rules():
    rng = np.random.default_rng(5)
    for _ in range(20):
        m = int(rng.integers(3, 14))
        ii, jj = rng.integers(0, 7, m), rng.integers(0, 7, m)
        jj = np.where(jj == ii, (jj + 1) % 7, jj)
        P, cov = rng.normal(size=(m, 3)), rng.normal(size=(m, 3, 3))
        trip, P3, cov3 = corr._distinct_triples(ii, jj, P, cov)
        want = [t for t in combinations(range(m), 3) if len({*ii[list(t)], *jj[list(t)]}) == 6]
        assert [tuple(t) for t in trip.tolist()] == want
        assert np.array_equal(P3, P[trip]) and np.array_equal(cov3, cov[trip])
        pop = rng.integers(1, 5, m)
        if want:
            chi2 = rng.choice([0.5, 3.0, 30.0, np.nan], len(want))
            key = lambda k: (-pop[list(want[k])].sum(), chi2[k], k)  # noqa: E731
            expect = sorted((k for k in range(len(want)) if chi2[k] <= 21.0), key=key)
            assert corr._ranked_triples(trip, chi2, pop, 21.0).tolist() == expect
        d = rng.uniform(20, 60, m)
        mode = float(d[0])
        used, expect = set(), []
        for p in sorted(range(m), key=lambda p: (-pop[p], abs(d[p] - mode), p)):
            if ii[p] not in used and jj[p] not in used:
                used |= {ii[p], jj[p]}
                expect.append(p)
        assert corr._most_probable_pairs(ii, jj, pop, d, mode) == expect
