"""Which blob is which LED in which view: correspondence in the complex image.

The six LED blobs of a complex image are two superimposed copies of one triangle. The
algorithm (after the paper's Section V, specialised to point features):

1. **Epipolar candidates.** Every ordered pair (i in the left view, j in the right) with
   a disparity ``u_i - u_j`` in the range of the configured depths and a reprojection
   residual (distance from the epipolar line, :mod:`psvs_sim.perception.stereo`) within
   ``epipolar_tol_px + k_sigma * noise`` is a candidate.
2. **Matrix of counters / most probable candidate.** Each blob's epipolar band is scanned
   and its candidates are counted by their distance (disparity, ``disparity_bin_px``
   wide bins). The distance with the largest population wins: it is the translation
   between the two views' copies of the target, and pairs near it are the most
   probable. It orders the hypotheses below and decides the pairing of a partial view.
3. **Rigid consistency.** Every choice of three candidate pairs using six distinct blobs
   is reconstructed; its triangle must be the target's under the propagated covariance
   (a loose side-length gate, then the weighted rigid fit of
   :func:`psvs_sim.perception.pose.identify_leds`). This is what makes
   interleaved views work: when the disparity is smaller than the triangle's width,
   several pairings satisfy the epipolar constraint but only the true one is the target.
4. **Decision.** Exactly one consistent pairing with an unambiguous apex: ``found``.
   Several different ones, an ambiguous apex, merged blobs (a blob with about twice the
   light or area of the others: the views overlap), or six blobs that form no target:
   ``ambiguous``. Fewer pairs than three: ``partial`` (pairs chosen by the most
   probable distance); nothing pairable: ``lost``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import kernel_input, njit
from psvs_sim.optics.reconstruction import pair_geometry
from psvs_sim.perception import pose, stereo
from psvs_sim.perception.detection import lower_median
from psvs_sim.perception.stereo import pair_covariance
from psvs_sim.perception.two_view import CalibratedPSVS, transform_covariance6
from psvs_sim.targets import LedTarget
from psvs_sim.validation import positive


@dataclass(frozen=True)
class MatchSettings:
    """Tolerances of :func:`match`. Lengths in metres, image distances in pixels."""

    z_min_m: float = 0.15  # working depths: candidate disparities come from this range
    z_max_m: float = 3.0
    epipolar_tol_px: float = 0.75  # model error allowed off the epipolar line ...
    k_sigma: float = 5.0  # ... plus this many standard deviations of the pair's noise
    model_sigma_m: float = 0.00025  # triangle deformation by the pinhole model (exact optics: chi2 < 9 to 1.3 m)
    fit_gate_chi2: float = pose.FIT_GATE_CHI2
    apex_margin_chi2: float = pose.APEX_MARGIN_CHI2
    disparity_bin_px: float = 2.0
    merge_ratio: float = 1.6  # flux or area this many times the median: two blobs merged
    max_pairs: int = 48  # candidate pairs kept (best residuals) before forming triples

    def __post_init__(self):
        if not 0 < self.z_min_m < self.z_max_m or not np.isfinite(self.z_max_m):
            raise InvalidInputError(f"MatchSettings needs 0 < z_min_m < z_max_m, got {self.z_min_m}, {self.z_max_m}")
        for name in ("epipolar_tol_px", "k_sigma", "model_sigma_m", "fit_gate_chi2", "apex_margin_chi2", "disparity_bin_px", "merge_ratio"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InvalidInputError(f"MatchSettings.{name} must be positive and finite, got {v}")


@dataclass
class Match:
    """Outcome of :func:`match`; indices refer to the input centroids."""

    status: str
    reason: str = ""
    left: list[int | None] = field(default_factory=lambda: [None] * 3)  # blob of LED k in the left view
    right: list[int | None] = field(default_factory=lambda: [None] * 3)
    points: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))  # LED order
    point_cov: np.ndarray | None = None  # (3, 3, 3)
    unlabelled: list[tuple[int, int, np.ndarray]] = field(default_factory=list)  # partial pairs
    T_cam_tob: np.ndarray | None = None
    covariance: np.ndarray | None = None
    fit_chi2: float | None = None
    disparity_mode_px: float | None = None
    n_hypotheses: int = 0


def _disparity_counters(d: np.ndarray, bin_px: float) -> tuple[np.ndarray, float | None]:
    """Population of each candidate's distance bin (its own and the two neighbouring bins,
    so a target tilted in depth still adds up) and the most populated distance (the lower
    median of the most populated bins' centres)."""
    if d.size == 0:
        return np.zeros(0), None
    return _counters_kernel(kernel_input(d), float(bin_px))


@njit
def _counters_kernel(d, bin_px):
    """:func:`_disparity_counters` of a non-empty float64 ``d``."""
    m = d.shape[0]
    bins = np.empty(m, np.int64)
    lo = hi = np.int64(math.floor(d[0] / bin_px))
    for k in range(m):
        bins[k] = np.int64(math.floor(d[k] / bin_px))
        lo, hi = min(lo, bins[k]), max(hi, bins[k])
    lo -= 1  # bin indices from 1, so each has two neighbours
    counts = np.zeros(hi - lo + 2, np.int64)
    for k in range(m):
        counts[bins[k] - lo] += 1
    pop = np.empty(m, np.int64)
    best = 0
    for k in range(m):
        i = bins[k] - lo
        pop[k] = counts[i - 1] + counts[i] + counts[i + 1]
        best = max(best, pop[k])
    # the lower median of the most populated candidates' bins, counted per bin
    best_counts = np.zeros(hi - lo + 2, np.int64)
    n_best = 0
    for k in range(m):
        if pop[k] == best:
            best_counts[bins[k] - lo] += 1
            n_best += 1
    rank = (n_best - 1) // 2
    i = 0
    while rank >= best_counts[i]:
        rank -= best_counts[i]
        i += 1
    return pop, (float(i + lo) + 0.5) * bin_px


class Candidates(NamedTuple):
    """The candidate pairs of :func:`candidate_pairs`, M of them: blob indices as left-view
    (``left``) and right-view (``right``) pixels (M,), disparities in pixels (M,), the
    reconstructed points (M, 3) and their covariances (M, 3, 3) in metres, and the epipolar
    residuals in pixels (M,)."""

    left: np.ndarray
    right: np.ndarray
    disparity_px: np.ndarray
    points: np.ndarray
    covariances: np.ndarray
    epipolar_px: np.ndarray


def candidate_pairs(config, centroids: np.ndarray, sigmas: np.ndarray, settings: MatchSettings = MatchSettings()) -> Candidates:
    """Step 1: every (left i, right j) on a common epipolar line at a plausible depth
    (:class:`Candidates`); with a calibrated general model (:class:`CalibratedPSVS`) the
    disparities and residuals are the rectified views' and the points and covariances in
    its camera frame.
    """
    c = np.asarray(centroids, dtype=float).reshape(-1, 2)
    sig = np.broadcast_to(np.asarray(sigmas, dtype=float), (len(c),))
    if isinstance(config, CalibratedPSVS):
        found = _candidates(config.equivalent, *config.rectify(c), sig, settings)
        R = config.T_cam_equivalent[:3, :3]
        return found._replace(points=config.to_camera(found.points), covariances=R @ found.covariances @ R.T)
    return _candidates(config, c, c, sig, settings)


def _candidates(config, cl: np.ndarray, cr: np.ndarray, sig: np.ndarray, settings: MatchSettings):
    """:func:`candidate_pairs` of (N, 2) centroids and (N,) sigmas already as float arrays,
    the centroids as left-view (``cl``) and as right-view pixels (``cr``; the same array
    for the paper's PSVS, whose views share the camera's pixels)."""
    d_min, d_max = stereo.disparity_range(config, settings.z_min_m, settings.z_max_m)
    cl = kernel_input(cl)
    window = CandidateWindow(0.8 * d_min, 1.25 * d_max, 0.02 * d_max, float(settings.epipolar_tol_px),
                             float(settings.k_sigma), float(settings.z_min_m), float(settings.z_max_m))
    return _candidates_kernel(cl, cl if cr is cl else kernel_input(cr), kernel_input(sig), config.pair_terms, window)


class CandidateWindow(NamedTuple):
    """What makes a pair a candidate (:func:`_candidates_kernel`): disparity in (d_lo, d_hi)
    pixels, rows closer than tol = tol0 + k_sigma hypot(sig_i, sig_j) pixels plus ``row_slack``
    (a cheap prefilter), epipolar residual within tol, depth in (z_min, z_max) metres."""

    d_lo: float
    d_hi: float
    row_slack: float
    tol0: float
    k_sigma: float
    z_min: float
    z_max: float


@njit
def _candidates_kernel(cl, cr, sig, terms, window):
    """Every ordered pair (i, j), i != j, of the centroids (N, 2), blob i as left-view pixel
    ``cl[i]`` and blob j as right-view pixel ``cr[j]``, in index order, inside the
    :class:`CandidateWindow`: its disparity and rows pass the prefilter, then it is
    reconstructed (:func:`psvs_sim.optics.reconstruction.pair_geometry` with the
    :class:`~psvs_sim.optics.kernel_terms.PairTerms` ``terms``) and kept when its epipolar
    residual and depth are inside the window; with its covariance
    (:func:`psvs_sim.perception.stereo.pair_covariance`): :class:`Candidates`. NaN centroids
    pass no test."""
    d_lo, d_hi, row_slack, tol0, k_sigma, z_min, z_max = window
    n = cl.shape[0]
    cap = n * (n - 1)
    ii, jj = np.empty(cap, np.int64), np.empty(cap, np.int64)
    d, resid = np.empty(cap), np.empty(cap)
    P, cov, J = np.empty((cap, 3)), np.empty((cap, 3, 3)), np.empty((3, 4))
    m = 0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dij = cl[i, 0] - cr[j, 0]
            tol = tol0 + k_sigma * math.hypot(sig[i], sig[j])
            if not (dij > d_lo and dij < d_hi and abs(cl[i, 1] - cr[j, 1]) < tol + row_slack):
                continue
            r = pair_geometry(cl[i, 0], cl[i, 1], cr[j, 0], cr[j, 1], terms, P[m], J)
            if not (r <= tol and P[m, 2] > z_min and P[m, 2] < z_max):
                continue
            pair_covariance(J, sig[i] * sig[i], sig[j] * sig[j], cov[m])
            ii[m], jj[m], d[m], resid[m] = i, j, dij, r
            m += 1
    return Candidates(ii[:m], jj[:m], d[:m], P[:m], cov[:m], resid[:m])


def pair_features(config, centroids: np.ndarray, sigmas: np.ndarray, settings: MatchSettings = MatchSettings(),
                  window_px: float | None = None, n_modes: int = 6):
    """Pair point features of any kind (circle centres, corners) between the two views by
    the most probable candidate distance (steps 1-2) alone: returns ([(left i, right j)],
    the winning distance in pixels or None). For a planar object roughly parallel to the
    image plane, like Fig. 12's pattern, all true pairs share one distance.

    A periodic object adds a trap the paper's single-edge criterion does not meet: the
    spacing between neighbours *within* one view is also a popular distance. The
    ``n_modes`` most populated distances are therefore each tried as a one-to-one
    matching (pairs within ``window_px``, default two counter bins, each blob used once),
    and the distance that pairs the most blobs wins (then the larger population): the
    true disparity pairs every feature, a within-view spacing leaves chains unpaired.
    """
    if window_px is not None:  # negative or NaN, it would pair nothing and make the mode NaN
        window_px = positive(window_px, "window_px", strict=False)
    ii, jj, d, _, _, _ = candidate_pairs(config, centroids, sigmas, settings)
    if ii.size == 0:
        return [], None
    window = 2 * settings.disparity_bin_px if window_px is None else float(window_px)
    pop, _ = _disparity_counters(d, settings.disparity_bin_px)
    best, best_key, best_mode = [], (-1, -1), None
    tried: list[float] = []
    for p in np.argsort(-pop, kind="stable"):
        mode = float(d[p])
        if any(abs(mode - t) <= window for t in tried):
            continue
        tried.append(mode)
        near = np.nonzero(np.abs(d - mode) <= window)[0]
        chosen = [int(near[k]) for k in _most_probable_pairs(ii[near], jj[near], pop[near], d[near], mode)]
        key = (len(chosen), int(pop[p]))
        if key > best_key:
            best, best_key, best_mode = chosen, key, float(np.median(d[chosen]))
        if len(tried) >= n_modes:
            break
    return [(int(ii[k]), int(jj[k])) for k in best], best_mode


def match(
    config,
    centroids: np.ndarray,
    sigmas: np.ndarray,
    target: LedTarget = LedTarget(),
    settings: MatchSettings = MatchSettings(),
    flux: np.ndarray | None = None,
    area: np.ndarray | None = None,
) -> Match:
    """Pair and identify LED blobs (see the module docstring). ``centroids`` (N, 2) pixels,
    ``sigmas`` (N,) centroid noise in pixels; ``flux``/``area`` (N,) enable the merged-blob test.
    A calibrated general model (:class:`CalibratedPSVS`) matches in its rectified views and
    reports in its camera frame."""
    c = np.asarray(centroids, dtype=float).reshape(-1, 2)
    n = len(c)
    sig = np.asarray(sigmas, dtype=float)
    if sig.shape != (n,):
        sig = np.broadcast_to(sig, (n,))
    if n < 2:
        return Match("lost", f"{n} blob(s): nothing to pair")
    if isinstance(config, CalibratedPSVS):
        return _in_camera_frame(config, _match(config.equivalent, *config.rectify(c), sig, target, settings, flux, area))
    return _match(config, c, c, sig, target, settings, flux, area)


def _in_camera_frame(config: CalibratedPSVS, m: Match) -> Match:
    """A match made in the equivalent PSVS of a general model, in the model's camera frame."""
    T = config.T_cam_equivalent
    R = T[:3, :3]
    m.points = config.to_camera(m.points)
    if m.point_cov is not None:
        m.point_cov = R @ m.point_cov @ R.T
    m.unlabelled = [(a, b, config.to_camera(p[None])[0]) for a, b, p in m.unlabelled]
    if m.T_cam_tob is not None:
        m.T_cam_tob = T @ m.T_cam_tob
        m.covariance = transform_covariance6(T, m.covariance)
    return m


def _match(config, cl, cr, sig, target, settings, flux, area) -> Match:
    """:func:`match` of the paper's PSVS ``config`` with the centroids as left-view and
    right-view pixels ``cl``, ``cr`` (the same array unless rectified)."""
    n = len(cl)
    merged = _merged_blobs(flux, area, settings.merge_ratio)

    ii, jj, d, P, cov, resid = _candidates(config, cl, cr, sig, settings)
    if ii.size == 0:
        if merged:
            return Match("ambiguous", f"blob(s) {merged} look like merged LEDs and nothing pairs")
        return Match("lost", f"{n} blob(s) but no pair on a common epipolar line at a plausible depth")
    if ii.size > settings.max_pairs:
        best = np.argsort(resid)[: settings.max_pairs]
        ii, jj, d, P, cov = ii[best], jj[best], d[best], P[best], cov[best]
    pop, mode = _disparity_counters(d, settings.disparity_bin_px)

    n_hyps, trip, ident = _consistent_triples(ii, jj, P, cov, pop, target, settings)
    if n_hyps == 1 and ident.ok:
        order = [trip[k] for k in ident.order]  # take: NumPy's fancy indexing, at a third of its cost here
        return Match("found", left=ii.take(order).tolist(), right=jj.take(order).tolist(), points=P.take(order, 0),
                     point_cov=cov.take(order, 0), T_cam_tob=ident.T_cam_tob, covariance=ident.covariance,
                     fit_chi2=float(ident.chi2.min()), disparity_mode_px=mode, n_hypotheses=1)
    out = Match("lost", disparity_mode_px=mode, n_hypotheses=n_hyps)
    if n_hyps == 1:
        # The pairing is known, the LED identity is not: report the pairs unlabelled.
        out.status, out.reason = "ambiguous", ident.reason
        out.unlabelled = [(int(ii[p]), int(jj[p]), P[p]) for p in trip]
        return out
    if n_hyps > 1:
        out.status, out.reason = "ambiguous", f"{n_hyps} different pairings of the blobs all match the target"
        return out
    if merged:
        out.status, out.reason = "ambiguous", f"blob(s) {merged} look like merged LEDs (views overlapping)"
        return out
    pairs = _most_probable_pairs(ii, jj, pop, d, mode)
    if len(pairs) >= 3:
        out.status = "ambiguous"
        out.reason = f"{len(pairs)} disjoint pairs but no three of them form the target's triangle"
        return out
    out.status = "partial"
    out.reason = f"{len(pairs)} LED(s) paired between the views, 3 needed for a pose"
    out.unlabelled = [(int(ii[p]), int(jj[p]), P[p]) for p in pairs]
    return out


def _merged_blobs(flux, area, ratio) -> list[int]:
    out = set()
    for x in (flux, area):
        if x is None:
            continue
        x = np.asarray(x, dtype=float)
        if x.size >= 2:
            out.update(np.nonzero(x > ratio * lower_median(x))[0].tolist())
    return sorted(out)


def _consistent_triples(ii, jj, P, cov, pop, target, settings):
    """Triples of candidate pairs on six distinct blobs whose triangle may be the target
    (loose side-length gate), most probable first, each identified exactly; those whose
    weighted fit passes the gate are the hypotheses. Returns (their number, the first's
    pair indices [3] and :class:`psvs_sim.perception.pose.Identity`), the first None when
    there is none (:func:`_hypotheses`)."""
    if len(ii) < 3:
        return 0, None, None
    test = pose.identification_test(settings.model_sigma_m, settings.fit_gate_chi2, settings.apex_margin_chi2)
    found = _hypotheses(kernel_input(ii, np.int64), kernel_input(jj, np.int64), kernel_input(P), kernel_input(cov),
                        kernel_input(pop, np.int64), pose.model_points(target), pose.side_models(target), test)
    if found.count == 0:
        return 0, None, None
    return found.count, found.triple.tolist(), pose.identity(found.decision, test.gate)


class Hypotheses(NamedTuple):
    """:func:`_hypotheses`' result: how many triples pass, the first's candidate-pair indices
    (3,) and its :class:`~psvs_sim.perception.pose.Decision`."""

    count: int
    triple: np.ndarray
    decision: pose.Decision


@njit
def _hypotheses(ii, jj, P, cov, pop, model, side_models, test):
    """:func:`_consistent_triples` in one kernel: the distinct-blob triples, their gate
    (:func:`psvs_sim.perception.pose.gate_kernel`), the ranking, and the identification
    (:func:`psvs_sim.perception.pose.identify_kernel` under the
    :class:`~psvs_sim.perception.pose.IdentificationTest` ``test``) of every ranked triple,
    counting those that pass (identified, or fitted within the gate): :class:`Hypotheses`. A
    non-finite identification ends the search and is returned as the first, so that its
    error is raised."""
    gate = test.gate
    trip, P3, cov3 = _distinct_triples(ii, jj, P, cov)
    chi2_gate = pose.gate_kernel(P3, cov3, side_models, test.model_sigma_m)
    count, status0, best0, second0 = 0, 0, 0, 0
    trip0, order0 = np.zeros(3, np.int64), np.zeros(3, np.int64)
    chi2_0, T0, cov0 = np.zeros(3), np.zeros((4, 4)), np.zeros((6, 6))
    for t in _ranked_triples(trip, chi2_gate, pop, gate):
        status, order, chi2, T, C, best, second = pose.identify_kernel(P3[t], cov3[t], model, test)
        if status == pose.NOT_FINITE or status == pose.IDENTIFIED or chi2.min() <= gate:
            if count == 0 or status == pose.NOT_FINITE:
                # element by element: an array assigned to a slice compiles Numba's formatted
                # shape-mismatch error, some seconds of every first start
                for a in range(3):
                    trip0[a], order0[a], chi2_0[a] = trip[t, a], order[a], chi2[a]
                for a in range(4):
                    for c in range(4):
                        T0[a, c] = T[a, c]
                for a in range(6):
                    for c in range(6):
                        cov0[a, c] = C[a, c]
                status0, best0, second0 = status, best, second
            if status == pose.NOT_FINITE:
                count = 1
                break
            count += 1
    return Hypotheses(count, trip0, pose.Decision(status0, order0, chi2_0, T0, cov0, best0, second0))


@njit
def _distinct_triples(ii, jj, P, cov):
    """(K, 3) every choice a < b < c of three candidate pairs (i, j) using six distinct
    blobs, in lexicographic order, with their points (K, 3, 3) and covariances (K, 3, 3, 3)."""
    m = ii.shape[0]
    trip = np.empty((m * (m - 1) * (m - 2) // 6, 3), np.int64)
    k = 0
    for a in range(m):
        for b in range(a + 1, m):
            if ii[b] == ii[a] or ii[b] == jj[a] or jj[b] == ii[a] or jj[b] == jj[a]:
                continue
            for c in range(b + 1, m):
                if (ii[c] == ii[a] or ii[c] == jj[a] or jj[c] == ii[a] or jj[c] == jj[a]
                        or ii[c] == ii[b] or ii[c] == jj[b] or jj[c] == ii[b] or jj[c] == jj[b]):
                    continue
                trip[k, 0], trip[k, 1], trip[k, 2] = a, b, c
                k += 1
    P3, cov3 = np.empty((k, 3, 3)), np.empty((k, 3, 3, 3))
    for t in range(k):
        for v in range(3):
            for a in range(3):
                P3[t, v, a] = P[trip[t, v], a]
                for c in range(3):
                    cov3[t, v, a, c] = cov[trip[t, v], a, c]
    return trip[:k], P3, cov3


@njit
def _ranked_triples(trip, chi2, pop, gate):
    """Indices of the triples whose gate chi^2 is within ``gate``, most populated distances
    first (the sum of their pairs' ``pop``), then by chi^2, ties in input order."""
    keep = np.empty(chi2.shape[0], np.int64)
    n = 0
    for t in range(chi2.shape[0]):
        if chi2[t] <= gate:  # NaN is not
            keep[n] = t
            n += 1
    keep = keep[:n]
    popsum, key = np.empty(n, np.int64), np.empty(n)
    for k in range(n):
        t = keep[k]
        popsum[k] = pop[trip[t, 0]] + pop[trip[t, 1]] + pop[trip[t, 2]]
        key[k] = chi2[t]
    order = _most_populated_first(popsum, key)
    for k in range(n):
        order[k] = keep[order[k]]
    return order


def _most_probable_pairs(ii, jj, pop, d, mode) -> list[int]:
    """Disjoint pairs, greedily from the most populated distance and nearest to the mode."""
    return _disjoint_pairs(kernel_input(ii, np.int64), kernel_input(jj, np.int64), kernel_input(pop, np.int64), kernel_input(d),
                           float(mode)).tolist()


@njit
def _disjoint_pairs(ii, jj, pop, d, mode):
    """:func:`_most_probable_pairs`: candidates ranked by population (descending), then by
    distance from the mode, each taken when neither of its blobs is used yet."""
    dist = np.empty(d.shape[0])
    n = 0
    for k in range(ii.shape[0]):
        dist[k] = abs(d[k] - mode)
        n = max(n, ii[k] + 1, jj[k] + 1)
    order = _most_populated_first(pop, dist)
    used = np.zeros(n, np.bool_)
    pairs = np.empty(ii.shape[0], np.int64)
    m = 0
    for p in order:
        if used[ii[p]] or used[jj[p]]:
            continue
        used[ii[p]] = used[jj[p]] = True
        pairs[m] = p
        m += 1
    return pairs[:m]


@njit
def _most_populated_first(pop, key):
    """Indices ordered by ``pop`` descending, then ``key`` (no NaN) ascending, ties in index
    order: np.lexsort((key, -pop)). An insertion sort: the lists are short (candidates
    and gated triples) and it compiles in a fraction of NumPy's sorts' time."""
    order = np.arange(pop.shape[0])
    for a in range(1, pop.shape[0]):
        o = order[a]
        b = a
        while b > 0 and (pop[order[b - 1]] < pop[o] or (pop[order[b - 1]] == pop[o] and key[order[b - 1]] > key[o])):
            order[b] = order[b - 1]
            b -= 1
        order[b] = o
    return order
