"""The cubic smoothing spline in time and memory linear in the number of samples.

The problem is SciPy's ``make_smoothing_spline`` (unit weights): the ``f`` minimising
``sum_i (y_i - f(x_i))**2 + lam * integral f''(x)**2 dx``, the natural cubic spline with a
knot at every ``x_i``, its ``lam`` chosen, when not given, by generalised cross-validation
(GCV) in SciPy's way (``minimize_scalar`` bounded to ``(0, n)``, the same criterion). SciPy
builds its banded matrices and runs GCV's banded inverse element by element in Python, about
15 us per sample and fit; the replay planner fits a path some hundred times.

Here the spline is in Reinsch's form (Green and Silverman, *Nonparametric Regression and
Generalized Linear Models*, 1994, sec. 2.3): the second derivatives ``gamma`` at the inner
knots solve ``(R + lam Q^T Q) gamma = Q^T y`` (``R`` tridiagonal, ``Q`` the n x (n - 2)
second divided differences, so the matrix is symmetric pentadiagonal and positive definite)
and the values at the knots are ``g = y - lam Q gamma``. Its LDL^T factorisation, the
solves and the three central bands of its inverse (Hutchinson and de Hoog's recursion,
which GCV's trace needs) are compiled loops (:mod:`psvs_sim.jit`), each O(n).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly
from scipy.optimize import minimize_scalar

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import kernel_input, njit

#: Fewest samples a smoothing spline takes (SciPy's limit, kept for the same answers).
MIN_SAMPLES = 5


@njit
def _ldl(d0, d1, d2, D, L1, L2):
    """``B = L D L^T`` of the symmetric pentadiagonal ``B`` (diagonal ``d0``, first and second
    off-diagonals ``d1``, ``d2``); ``L`` is unit lower triangular with subdiagonals ``L1``, ``L2``.
    No pivoting: ``B`` is positive definite."""
    m = d0.shape[0]
    for j in range(m):
        dj = d0[j]
        s1 = d1[j] if j < m - 1 else 0.0
        if j >= 1:
            dj -= L1[j - 1] * L1[j - 1] * D[j - 1]
            if j < m - 1:
                s1 -= L2[j - 1] * L1[j - 1] * D[j - 1]
        if j >= 2:
            dj -= L2[j - 2] * L2[j - 2] * D[j - 2]
        D[j] = dj
        if j < m - 1:
            L1[j] = s1 / dj
        if j < m - 2:
            L2[j] = d2[j] / dj


@njit
def _solve(D, L1, L2, b):
    """``b <- B^{-1} b`` (``b`` (m, k)) with the factors of :func:`_ldl`."""
    m, k = b.shape
    for c in range(k):
        for j in range(1, m):
            b[j, c] -= L1[j - 1] * b[j - 1, c]
            if j >= 2:
                b[j, c] -= L2[j - 2] * b[j - 2, c]
        for j in range(m):
            b[j, c] /= D[j]
        for j in range(m - 2, -1, -1):
            b[j, c] -= L1[j] * b[j + 1, c]
            if j <= m - 3:
                b[j, c] -= L2[j] * b[j + 2, c]


@njit
def _trace_inverse_times(D, L1, L2, m0, m1, m2):
    """``trace(B^{-1} M)`` for a symmetric pentadiagonal ``M`` (bands ``m0``, ``m1``, ``m2``):
    only the three central bands of ``S = B^{-1}`` meet ``M``, and ``S = D^{-1} L^{-1} +
    (I - L^T) S`` gives them row by row from the last (Hutchinson and de Hoog 1985)."""
    m = D.shape[0]
    s11 = s12 = s22 = 0.0  # S[j+1, j+1], S[j+1, j+2], S[j+2, j+2], from the rows below
    total = 0.0
    for j in range(m - 1, -1, -1):
        l1 = L1[j] if j < m - 1 else 0.0
        l2 = L2[j] if j < m - 2 else 0.0
        a2 = -l1 * s12 - l2 * s22  # S[j, j+2]
        a1 = -l1 * s11 - l2 * s12  # S[j, j+1]
        a0 = 1.0 / D[j] - l1 * a1 - l2 * a2  # S[j, j]
        total += a0 * m0[j]
        if j < m - 1:
            total += 2.0 * a1 * m1[j]
        if j < m - 2:
            total += 2.0 * a2 * m2[j]
        s22, s12, s11 = s11, a1, a0
    return total


class SmoothingProblem:
    """The cubic smoothing splines through samples at the abscissae ``x`` (n,), strictly
    increasing, at least :data:`MIN_SAMPLES`: the bands of ``R`` and ``Q^T Q`` are computed
    once and serve every column and every ``lam``."""

    def __init__(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim != 1 or len(x) < MIN_SAMPLES:
            raise InvalidInputError(f"a smoothing spline needs at least {MIN_SAMPLES} abscissae (1-D), got shape {x.shape}")
        h = np.diff(x)
        if not np.all(np.isfinite(x)) or np.any(h <= 0):
            raise InvalidInputError("the abscissae of a smoothing spline must be finite and strictly increasing")
        self.x, self.h, self.n = x, h, len(x)
        inv = 1.0 / h
        # Column j of Q (inner knot j + 1) holds a, b, c in rows j, j + 1, j + 2.
        self.a, self.c = inv[:-1], inv[1:]
        self.b = -(self.a + self.c)
        a, b, c = self.a, self.b, self.c
        self.r0, self.r1 = (h[:-1] + h[1:]) / 3.0, h[1:-1] / 6.0
        self.m0 = a * a + b * b + c * c
        self.m1 = b[:-1] * a[1:] + c[:-1] * b[1:]
        self.m2 = c[:-2] * a[2:]
        m = self.n - 2
        self._D, self._L1, self._L2 = np.empty(m), np.empty(m - 1), np.empty(m - 2)

    def _factor(self, lam: float) -> None:
        _ldl(self.r0 + lam * self.m0, self.r1 + lam * self.m1, lam * self.m2, self._D, self._L1, self._L2)

    def _q(self, gamma: np.ndarray) -> np.ndarray:
        """``Q @ gamma`` (n, k) from the inner second derivatives (n - 2, k)."""
        out = np.zeros((self.n, gamma.shape[1]))
        out[:-2] += self.a[:, None] * gamma
        out[1:-1] += self.b[:, None] * gamma
        out[2:] += self.c[:, None] * gamma
        return out

    def _gamma(self, y: np.ndarray, lam: float) -> np.ndarray:
        """The inner second derivatives (n - 2, k) of the spline of ``y`` (n, k) at weight ``lam``."""
        self._factor(lam)
        slope = np.diff(y, axis=0) / self.h[:, None]
        gamma = kernel_input(slope[1:] - slope[:-1])  # Q^T y
        _solve(self._D, self._L1, self._L2, gamma)
        return gamma

    def knots(self, y, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """Values and second derivatives (each (n, k)) at the knots of the spline of ``y``
        (n, k) at weight ``lam >= 0``; the second derivative is 0 at both ends."""
        gamma = self._gamma(y, float(lam))
        g = y - lam * self._q(gamma)
        second = np.zeros_like(g)
        second[1:-1] = gamma
        return g, second

    def gcv(self, lam: float, y) -> float:
        """SciPy's GCV criterion at ``lam > 0`` of the column ``y`` (n,): the mean squared residual
        over ``(1 - trace(A) / n)**2``, ``A`` the influence matrix. ``n - trace(A) = lam
        trace(B^{-1} Q^T Q)`` is taken as such, not as a difference of two near-equal numbers."""
        y = y.reshape(-1, 1)
        gamma = self._gamma(y, lam)
        resid = lam * self._q(gamma)
        free = lam * _trace_inverse_times(self._D, self._L1, self._L2, self.m0, self.m1, self.m2)
        # A sum, not a dot product: BLAS threads its long dot products, which on a busy
        # machine costs more than the whole fit.
        return float(np.sum(resid * resid) / self.n) / (free / self.n) ** 2

    def gcv_lam(self, y) -> float:
        """The weight GCV chooses for the column ``y`` (n,), searched as SciPy does
        (``minimize_scalar``, bounded to ``(0, n)``)."""
        y = np.asarray(y, dtype=float)
        est = minimize_scalar(self.gcv, bounds=(0, self.n), method="bounded", args=(y,))
        if not est.success:
            raise InvalidInputError(f"generalised cross-validation found no smoothing weight: {est.message}")
        return float(est.x)

    def spline(self, g: np.ndarray, second: np.ndarray) -> PPoly:
        """The piecewise cubic through values ``g`` with second derivatives ``second`` at the
        knots (each (n,) or (n, k)), as a ``PPoly`` (extrapolating its end pieces)."""
        h = self.h.reshape((-1,) + (1,) * (g.ndim - 1))
        slope = np.diff(g, axis=0) / h - h * (2.0 * second[:-1] + second[1:]) / 6.0
        c = np.stack([np.diff(second, axis=0) / (6.0 * h), 0.5 * second[:-1], slope, g[:-1]])
        return PPoly(c, self.x)


def smoothing_spline(x, y, lam=None) -> PPoly:
    """``make_smoothing_spline(x, y, lam=lam)`` (unit weights) in linear time: ``y`` (n,) or
    (n, k); ``lam`` a weight for all columns, or None for each column's GCV weight."""
    prob = SmoothingProblem(x)
    y = np.asarray(y, dtype=float)
    if y.shape[:1] != (prob.n,) or y.ndim > 2 or not np.all(np.isfinite(y)):
        raise InvalidInputError(f"a smoothing spline needs finite ordinates of shape ({prob.n},) or ({prob.n}, k), "
                                f"got shape {y.shape}")
    cols = y.reshape(prob.n, -1)
    if lam is None:
        fits = [prob.knots(cols[:, [k]], prob.gcv_lam(cols[:, k])) for k in range(cols.shape[1])]
        g, second = (np.hstack(parts) for parts in zip(*fits))
    else:
        if not np.isfinite(lam) or lam < 0:
            raise InvalidInputError(f"the smoothing weight lam must be finite and >= 0, got {lam}")
        g, second = prob.knots(cols, lam)
    return prob.spline(g.reshape(y.shape), second.reshape(y.shape))
