"""The compiled correspondence kernels against independent truths: the candidate pairs
against a per-pair loop over the public optics (reconstruct, pinhole reprojection, a
finite-difference Jacobian), the counters against hand-derived bins, the triple
enumeration, ranking and greedy pairing against plain-Python versions of their rules, the
side-length gate against its NumPy statement, and the whole hypothesis search against a
plain loop over the public identify_leds."""

import math
from itertools import combinations

import numpy as np
import pytest
from led_scenes import random_pose

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import PSVSConfig, project_pinhole, reconstruct
from psvs_sim.perception import correspondence as corr
from psvs_sim.perception import pose, stereo
from psvs_sim.perception.correspondence import MatchSettings, candidate_pairs
from psvs_sim.targets import LedTarget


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


def plain_counters(d, bin_px):
    """_disparity_counters in NumPy: bin b_k = floor(d_k / bin_px); pop_k = how many bins
    lie within one of b_k; the mode is the centre of the lower median of the most populated
    candidates' bins."""
    b = np.floor(d / bin_px)
    pop = (np.abs(b[:, None] - b[None]) <= 1).sum(axis=1)
    top = np.sort(b[pop == pop.max()])
    return pop, (top[(len(top) - 1) // 2] + 0.5) * bin_px


def test_disparity_counters_equal_their_numpy_statement():
    """Random disparities (negative ones too, and clusters that tie), several bin widths."""
    rng = np.random.default_rng(11)
    for trial in range(200):
        m = int(rng.integers(1, 25))
        centres = rng.uniform(-50, 400, int(rng.integers(1, 4)))
        d = rng.choice(centres, m) + rng.normal(0, rng.choice([0.5, 3.0, 20.0]), m)
        if trial % 4 == 0:
            d = np.round(d)  # values on bin edges
        bin_px = float(rng.choice([0.5, 1.0, 2.0, 3.0, 7.5]))
        pop, mode = corr._disparity_counters(d, bin_px)
        want_pop, want_mode = plain_counters(d, bin_px)
        assert pop.tolist() == want_pop.tolist()
        assert mode == want_mode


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
            chi2 = rng.choice([0.5, 3.0, 21.0, 30.0, np.nan], len(want))  # 21: at the gate, kept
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
    empty = np.zeros(0, np.int64)
    assert corr._most_probable_pairs(empty, empty, empty, np.zeros(0), 40.0) == []


def plain_gate_chi2(P3, cov3, side_models, model_sigma_m):
    """pose.gate_kernel in NumPy: min over the apex choice r of sum_a (s_a - model_ra)^2 /
    var_a, side a = |P_(a+1) - P_(a+2)|, var_a = the traces of its endpoints' covariances."""
    sides = np.linalg.norm(P3[:, [1, 2, 0]] - P3[:, [2, 0, 1]], axis=2)
    tr = np.trace(cov3, axis1=2, axis2=3)
    var = tr.sum(axis=1, keepdims=True) - tr + model_sigma_m**2
    return (((sides[:, None, :] - side_models[None]) ** 2) / var[:, None, :]).sum(axis=2).min(axis=1)


def plain_hypotheses(ii, jj, P, cov, pop, target, s: MatchSettings):
    """Step 3 of the module docstring as a plain loop: every triple of pairs on six distinct
    blobs, the side-length gate, most populated distances first (then gate chi^2, then
    index), each identified by the public pose.identify_leds; (count of those identified or
    fitted within the gate, the first's triple, its Identity)."""
    trips = [t for t in combinations(range(len(ii)), 3) if len({*ii[list(t)], *jj[list(t)]}) == 6]
    if not trips:
        return 0, None, None
    T = np.array(trips)
    gate = plain_gate_chi2(P[T], cov[T], pose.side_models(target), s.model_sigma_m)
    ranked = sorted((k for k in range(len(trips)) if gate[k] <= s.fit_gate_chi2),
                    key=lambda k: (-pop[T[k]].sum(), gate[k], k))
    count, first = 0, (None, None)
    for k in ranked:
        ident = pose.identify_leds(P[T[k]], cov[T[k]], target, s.model_sigma_m, s.fit_gate_chi2, s.apex_margin_chi2)
        if ident.ok or ident.chi2.min() <= s.fit_gate_chi2:
            if count == 0:
                first = (list(trips[k]), ident)
            count += 1
    return (count, *first) if count else (0, None, None)


def test_hypothesis_search_equals_a_plain_loop():
    """corr._consistent_triples (the compiled _hypotheses) against plain_hypotheses on scenes
    with one target, two targets' worth of interleaved blobs (several pairings), and clutter."""
    cfg, s, target = PSVSConfig(), MatchSettings(), LedTarget()
    rng = np.random.default_rng(21)
    counts = []
    for trial in range(12):
        _, uv = random_pose(rng, cfg, z_range=(0.3, 1.4))
        c = uv.reshape(-1, 2) + rng.normal(0, 0.2, (6, 2))
        if trial % 3 == 1:  # the same triangle again, shifted along the rows: extra pairings
            c = np.vstack([c, c + [rng.uniform(-40, 40), 0.0]])
        elif trial % 3 == 2:
            c = np.vstack([c, c[rng.integers(6, size=3)] + np.column_stack([rng.uniform(-60, 60, 3), rng.normal(0, 0.3, 3)])])
        sig = np.full(len(c), 0.2)
        ii, jj, d, P, cov, resid = candidate_pairs(cfg, c, sig, s)
        if len(ii) > s.max_pairs:
            best = np.argsort(resid)[: s.max_pairs]
            ii, jj, d, P, cov = ii[best], jj[best], d[best], P[best], cov[best]
        pop, _ = corr._disparity_counters(d, s.disparity_bin_px)
        n, trip, ident = corr._consistent_triples(ii, jj, P, cov, pop, target, s)
        n_ref, trip_ref, ident_ref = plain_hypotheses(ii, jj, P, cov, pop, target, s)
        assert (n, trip) == (n_ref, trip_ref)
        if n:
            assert ident.order == ident_ref.order and np.array_equal(ident.chi2, ident_ref.chi2)
            assert (ident.T_cam_tob is None) == (ident_ref.T_cam_tob is None)
            if ident.T_cam_tob is not None:
                assert np.array_equal(ident.T_cam_tob, ident_ref.T_cam_tob)
                assert np.array_equal(ident.covariance, ident_ref.covariance)
        counts.append(n)
    assert 1 in counts and max(counts) > 1  # single and several consistent pairings both met


def test_gate_kernel_equals_its_numpy_statement():
    rng = np.random.default_rng(4)
    target = LedTarget()
    P3 = pose.model_points(target)[None] + rng.normal(0, 2e-3, (50, 3, 3))
    P3[:10] = P3[:10, rng.permutation(3)]  # other apex orders
    P3[30:] += rng.normal(0, 0.02, (20, 3, 3))  # deformed: some fail the gate
    A = rng.normal(size=(50, 3, 3, 3)) * 1e-3
    cov3 = A @ np.swapaxes(A, -1, -2)
    want = plain_gate_chi2(P3, cov3, pose.side_models(target), 2.5e-4)
    got = pose.gate_chi2(P3, cov3, target, 2.5e-4)
    assert np.allclose(got, want, rtol=1e-12, atol=0) and (want < 21.0).any() and (want > 21.0).any()


def test_row_prefilter_is_strict_at_tol_plus_slack():
    """A pair whose rows differ by exactly tol + row_slack (the kernel's own float sum: blob
    rows 0 and that number, so the difference is exact) is refused by the prefilter, one ulp
    less passes it and, its epipolar residual (26.4 px, half the row difference) being within
    tol (36.1 px at sigma 5 px), is a candidate."""
    cfg, s, sig = PSVSConfig(), MatchSettings(), 5.0
    _, d_max = stereo.disparity_range(cfg, s.z_min_m, s.z_max_m)
    bound = (s.epipolar_tol_px + s.k_sigma * math.hypot(sig, sig)) + 0.02 * d_max
    at = candidate_pairs(cfg, np.array([[420.0, 0.0], [220.0, bound]]), sig, s)
    assert at.left.size == 0
    below = candidate_pairs(cfg, np.array([[420.0, 0.0], [220.0, np.nextafter(bound, 0.0)]]), sig, s)
    assert below.left.tolist() == [0] and below.right.tolist() == [1]
    assert below.epipolar_px[0] <= s.epipolar_tol_px + s.k_sigma * math.hypot(sig, sig)
    # farther apart than that, refused even where the residual alone would pass (read with
    # a tolerance 6 px looser, which moves the prefilter's bound past these rows)
    beyond = np.array([[420.0, 0.0], [220.0, bound + 5.0]])
    assert candidate_pairs(cfg, beyond, sig, s).left.size == 0
    loose_rows = candidate_pairs(cfg, beyond, sig, MatchSettings(epipolar_tol_px=s.epipolar_tol_px + 6.0))
    assert loose_rows.left.size == 1 and loose_rows.epipolar_px[0] <= s.epipolar_tol_px + s.k_sigma * math.hypot(sig, sig)


def test_a_non_finite_covariance_ends_the_search_with_its_error():
    """Hand-built candidates: the target's triangle at 0.6 m (pairs 0-2, the most populated)
    and a copy 10 cm to the side (pairs 3-5) whose last covariance has a NaN off its diagonal
    (its trace, all the side gate reads, is finite): the first hypothesis is found, then the
    NaN one's identification must raise, not be skipped or counted."""
    X = pose.model_points(LedTarget()) + [0.0, 0.0, 0.6]
    P = np.vstack([X, X + [0.1, 0.0, 0.0]])
    cov = np.tile(np.eye(3) * 1e-8, (6, 1, 1))
    ii, pop = np.array([0, 1, 2, 6, 7, 8]), np.array([5, 5, 5, 1, 1, 1])
    n, trip, ident = corr._consistent_triples(ii, ii + 3, P, cov, pop, LedTarget(), MatchSettings())
    assert n >= 2 and trip == [0, 1, 2] and ident.order == (0, 1, 2)
    # no hypothesis: two pairs, or the triangle 1.5 times too large
    assert corr._consistent_triples(ii[:2], ii[:2] + 3, P[:2], cov[:2], pop[:2], LedTarget(), MatchSettings()) == (0, None, None)
    assert corr._consistent_triples(ii, ii + 3, 1.5 * P, cov, pop, LedTarget(), MatchSettings()) == (0, None, None)
    cov[5, 0, 1] = np.nan
    with pytest.raises(InvalidInputError, match="must be finite"):
        corr._consistent_triples(ii, ii + 3, P, cov, pop, LedTarget(), MatchSettings())


def test_default_epipolar_tolerance_is_three_quarters_of_a_pixel_plus_five_sigma():
    """MatchSettings' defaults (0.75 px model error plus 5 sigma of the pair): pairs 200 px
    apart with rows 0 to 4 px apart, whose residuals (about half that) are read with a
    tolerance loose enough to keep them all, are candidates by default exactly when their
    residual is within 0.75 + 5 hypot(sigma_i, sigma_j)."""
    cfg = PSVSConfig(case=2)
    loose = MatchSettings(epipolar_tol_px=50.0)
    seen = set()
    for sig in (0.01, 0.1):
        tol = 0.75 + 5.0 * math.hypot(sig, sig)
        for dv in np.linspace(0.0, 4.0, 201):
            c = np.array([[420.0, 200.0], [220.0, 200.0 + dv]])
            r = candidate_pairs(cfg, c, sig, loose).epipolar_px
            assert r.size == 1
            kept = candidate_pairs(cfg, c, sig).left.size == 1
            assert kept == (r[0] <= tol), (sig, dv, r[0])
            seen.add(kept)
    assert seen == {True, False}
