"""The closed-form chi^2 lower bound behind identify_leds' shortcut: it never exceeds the
weighted fit's chi^2 (so a labelling it rules out really loses), and identify_leds decides
exactly as when all three labellings are fitted."""

import numpy as np
import pytest

from psvs_sim.geometry import make_pose, rpy_to_matrix, transform_points
from psvs_sim.jit import kernel_input
from psvs_sim.perception import pose
from psvs_sim.targets import LedTarget


def _labellings(points):
    """(3, 3) LED orders of one measured triangle for apex = vertex 0, 1, 2 (the kernel ``pose._orders``)."""
    return pose._orders(kernel_input(points))


def _weighted_kabsch(p, w, m):
    """The kernel ``pose._kabsch`` of one triangle: min over rigid motions of
    sum_k w_k |p_k - R m_k - t|^2 and its T (4, 4), for planar model points ``m``."""
    m = kernel_input(m).copy()
    m.setflags(write=False)  # the type pose.model_points gives every kernel
    bound, T = pose._kabsch(kernel_input(p)[None], kernel_input(w)[None], m)
    return bound[0], T[0]


TARGET = LedTarget()


def _random_covariances(rng, n):
    """(n, 3, 3) anisotropic covariances: depth-like elongated, as a stereo sensor's."""
    Q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    s = rng.uniform(1e-4, 2e-3, (n, 3)) ** 2
    s[:, 2] *= rng.uniform(10, 1000, n)
    return np.einsum("nij,nj,nkj->nik", Q, s, Q)


def test_lower_bound_never_exceeds_the_weighted_fit():
    rng = np.random.default_rng(0)
    for _ in range(200):
        T = make_pose(rpy_to_matrix(*rng.uniform(-0.6, 0.6, 3)), rng.uniform(-0.1, 0.1, 3) + [0, 0, 0.6])
        P = transform_points(T, TARGET.led_positions()) + rng.normal(0, 2e-3, (3, 3))
        C = _random_covariances(rng, 3)
        orders = _labellings(P)
        bound = pose.chi2_lower_bound(P[orders], C[orders], TARGET)
        _, chi2 = pose.fit_pose_weighted(P[orders], C[orders], TARGET, iterations=100, tol=1e-9)
        assert np.all(bound <= chi2 * (1 + 1e-9) + 1e-9)


def test_isotropic_bound_is_the_fit():
    """With isotropic covariances the bound is the weighted fit itself (Kabsch/Horn)."""
    rng = np.random.default_rng(1)
    P = transform_points(make_pose(t=[0.02, 0.0, 0.5]), TARGET.led_positions()) + rng.normal(0, 1e-3, (3, 3))
    C = np.eye(3)[None] * np.array([1e-6, 4e-6, 2e-6])[:, None, None]
    _, chi2 = pose.fit_pose_weighted(P, C, TARGET, iterations=100, tol=1e-12)
    bound = pose.chi2_lower_bound(P, C, TARGET)
    assert bound <= chi2 and bound == pytest.approx(chi2, rel=2e-3)  # LM stops at 0.1 % of chi^2


@pytest.mark.parametrize("sigma_m", [1e-4, 1e-3, 3e-3, 6e-3])
def test_shortcut_decides_as_the_full_fit(sigma_m):
    """identify_leds against its decision rule evaluated with all three full fits."""
    rng = np.random.default_rng(int(sigma_m * 1e5))
    for _ in range(60):
        T = make_pose(rpy_to_matrix(*rng.uniform(-0.5, 0.5, 3)), [0.0, 0.0, rng.uniform(0.4, 1.4)])
        P = transform_points(T, TARGET.led_positions()) + rng.normal(0, sigma_m, (3, 3))
        cov = _random_covariances(rng, 3) * (sigma_m / 1e-3) ** 2
        perm = rng.permutation(3)
        ident = pose.identify_leds(P[perm], cov[perm], TARGET, 2.5e-4)
        orders = _labellings(P[perm])
        C = cov[perm][orders] + 2.5e-4**2 / 2 * np.eye(3)
        _, chi2 = pose.fit_pose_weighted(P[perm][orders], C, TARGET)
        r = np.sort(chi2)
        ok = r[0] <= pose.FIT_GATE_CHI2 and r[1] - r[0] >= pose.APEX_MARGIN_CHI2
        assert ident.ok == ok
        if ok:
            assert [perm[k] for k in ident.order] == [0, 1, 2]
            assert ident.chi2.min() == pytest.approx(r[0], abs=1e-3)


def _svd_kabsch(p, w, m):
    """Reference weighted Kabsch/Horn by the 3x3 SVD with the reflection fix."""
    wn = w / w.sum()
    pc, mc = p - wn @ p, m - wn @ m
    U, _, Vt = np.linalg.svd((mc * w[:, None]).T @ pc)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    r = pc - mc @ R.T
    return (w * (r * r).sum(axis=1)).sum(), R, wn @ p - R @ (wn @ m)


def test_planar_kabsch_equals_the_svd_solution_and_survives_collinear_triangles():
    """The closed-form (planar-model) weighted Kabsch of the bound against the SVD one, on
    random triangles, nearly collinear and exactly collinear ones (finite bound equal to
    the SVD's, a proper rotation; the rotation itself is not unique when collinear)."""
    rng = np.random.default_rng(5)
    m = TARGET.led_positions()
    for k in range(800):
        p = rng.normal(0, 0.05, (3, 3)) + [0, 0, 0.6]
        if k % 4:  # off the line by 1e-4, 1e-9 or 0 m
            p[2] = p[0] + (p[1] - p[0]) * rng.uniform(-2, 2) + rng.normal(0, (0.0, 1e-4, 1e-9, 0.0)[k % 4], 3)
        w = rng.uniform(1e4, 1e7, 3)
        bound, T = _weighted_kabsch(p, w, m)
        ref, R, t = _svd_kabsch(p, w, m)
        assert np.isfinite(bound) and bound == pytest.approx(ref, rel=1e-9, abs=1e-9 * w.sum() * 1e-4)
        Rn = T[:3, :3]
        assert np.abs(Rn @ Rn.T - np.eye(3)).max() < 1e-10 and np.linalg.det(Rn) == pytest.approx(1.0, abs=1e-10)
        r = p - m @ Rn.T - T[:3, 3]
        assert (w * (r * r).sum(axis=1)).sum() == pytest.approx(ref, rel=1e-9, abs=1e-9)  # T attains the bound
        if k % 4 < 2:
            assert np.abs(Rn - R).max() < 1e-9 and np.abs(T[:3, 3] - t).max() < 1e-12


def test_a_non_planar_target_is_refused():
    """The closed-form fit assumes the LEDs at z = 0 in the TOB frame: a target that breaks
    it gets a clear error, not a silently wrong pose."""
    from psvs_sim.errors import ModelError

    class Bent(LedTarget):
        def led_positions(self):
            m = super().led_positions()
            m[0, 2] = 0.01
            return m

    P = transform_points(make_pose(t=[0, 0, 0.5]), TARGET.led_positions())
    with pytest.raises(ModelError, match="z = 0"):
        pose.fit_pose(P, Bent())


def test_shortcut_decides_as_the_full_fit_where_fits_are_near_the_gate_and_margin():
    """Points drawn from their own covariances (0.2 to 1.5 mm, the default target's legs
    only 1.7 mm longer than its base), so the identified labelling's chi^2 spreads over
    the 3-dof distribution and the runner-up often trails by less than the margin: the
    decision must be the full rule's (every labelling fitted), also where a test fit of
    chi^2 8-21 and a close second bound would pass a rule that added instead of subtracted
    the test fit (the scenes must contain such cases)."""
    rng = np.random.default_rng(3)
    ms, added = 2.5e-4, 2.5e-4**2 / 2
    near, decided, ambiguous, shortcuts = 0, 0, 0, 0
    for _ in range(150):
        T = make_pose(rpy_to_matrix(*rng.uniform(-0.5, 0.5, 3)), [0.0, 0.0, rng.uniform(0.4, 1.4)])
        s = rng.uniform(2e-4, 1.5e-3)
        Q = np.linalg.qr(rng.normal(size=(3, 3, 3)))[0]
        cov = np.einsum("nij,nj,nkj->nik", Q, (s * rng.uniform(0.5, 1.5, (3, 3))) ** 2, Q)
        noise = [rng.multivariate_normal(np.zeros(3), c + added * np.eye(3)) for c in cov]
        P = transform_points(T, TARGET.led_positions()) + np.array(noise)
        ident = pose.identify_leds(P, cov, TARGET, ms)
        orders = _labellings(P)
        C = cov[orders] + added * np.eye(3)
        _, chi2 = pose.fit_pose_weighted(P[orders], C, TARGET)
        bound_k = pose.chi2_lower_bound(P[orders], C, TARGET)
        r = np.sort(chi2)
        ok = r[0] <= pose.FIT_GATE_CHI2 and r[1] - r[0] >= pose.APEX_MARGIN_CHI2
        assert ident.ok == ok
        decided += ok
        if ok:  # each other entry is its labelling's fit, or its bound when that leads by the margin
            for k in range(3):
                if k != ident.order[0] and ident.chi2[k] != pytest.approx(chi2[k], rel=3e-14):
                    # the kernel's bound (measured 3.8e-13 relative: weights 1 / (lambda_max(C) + added)
                    # there, 1 / lambda_max(C + added I) here), leading the fit (within the stopping rule)
                    assert ident.chi2[k] == pytest.approx(bound_k[k], rel=1.2e-12)
                    assert bound_k[k] - r[0] >= pose.APEX_MARGIN_CHI2 - 3 * (pose.TOL + 1e-3 * r[0])
                    shortcuts += 1
        if not ok:  # all three fitted: their chi^2, and the reason names the best and the runner-up
            # the same fits (measured 9.6e-15 relative: C + added I decomposed, or C's eigenvalues + added)
            assert np.abs(ident.chi2 - chi2).max() <= 3e-14 * chi2.max()
            r = np.sort(ident.chi2)
            if r[0] > pose.FIT_GATE_CHI2:
                assert ident.reason == f"the triangle does not match the target (chi2 {r[0]:.1f} > {pose.FIT_GATE_CHI2})"
            else:
                assert ident.reason == f"apex ambiguous: chi2 {r[0]:.1f} vs {r[1]:.1f} for another apex"
                ambiguous += 1
        bound = pose.chi2_lower_bound(P[orders], C, TARGET)  # the kernel's bound: weights 1 / lambda_max(C)
        first = int(np.argmin(bound))
        others = [bound[k] for k in range(3) if k != first]
        if chi2[first] <= pose.FIT_GATE_CHI2 and min(others) - chi2[first] < pose.APEX_MARGIN_CHI2 <= min(others) + chi2[first] and not ok:
            near += 1
    assert near >= 3 and 10 < decided < 140 and ambiguous > 10 and shortcuts > 10


def test_the_shortcut_holds_when_the_bounds_lead_by_exactly_the_margin():
    """'Every other labelling's bound exceeds the test fit's chi^2 by the margin': a lead
    equal to the margin (the kernel's own float difference) still skips the other fits,
    whose chi^2 entries stay their bounds; a margin one ulp larger fits them (entries above
    the bounds: with anisotropic covariances a fit's chi^2 exceeds its bound)."""
    rng = np.random.default_rng(12)
    P = transform_points(make_pose(rpy_to_matrix(0.2, -0.3, 0.5), [0.01, 0.0, 0.7]), TARGET.led_positions())
    P = P + rng.normal(0, 1e-4, (3, 3))
    cov = np.array([np.diag([1.0, 2.0, 9.0]), np.diag([2.0, 1.0, 6.0]), np.diag([1.5, 1.0, 12.0])]) * 1e-8  # 0.1-0.35 mm
    loose = pose.identify_leds(P, cov, TARGET, 2.5e-4, margin=1e-9)  # the shortcut: the others' chi^2 are bounds
    best = int(np.argmin(loose.chi2))
    others = [k for k in range(3) if k != best]
    lead = min(loose.chi2[k] - loose.chi2[best] for k in others)
    assert pose.APEX_MARGIN_CHI2 < lead < 1e6  # a clear identity: the margin is the only thing moved
    at = pose.identify_leds(P, cov, TARGET, 2.5e-4, margin=lead)
    assert at.ok and at.order == loose.order and np.array_equal(at.chi2, loose.chi2)
    above = pose.identify_leds(P, cov, TARGET, 2.5e-4, margin=np.nextafter(lead, np.inf))
    assert all(above.chi2[k] > loose.chi2[k] for k in others)
