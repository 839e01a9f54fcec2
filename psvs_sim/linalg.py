"""Small dense linear algebra as compiled kernels (:mod:`psvs_sim.jit`): what perception's
pose fit, control's damped least squares and the inverse kinematics share, written as loops because their
matrices are 3x3 to 6x6, where NumPy's and LAPACK's cost per call (about a microsecond)
and not the arithmetic sets the time.

* :func:`eigh3` -- the symmetric 3x3 eigen-decomposition (``numpy.linalg.eigh``);
* :func:`cholesky`, :func:`cholesky_solve` -- ``numpy.linalg.cholesky`` and the solve with it;
* :func:`solve_into`, :func:`inverse_into` -- ``numpy.linalg.solve`` / ``inv`` in place;
* :func:`exp_so3_into` -- Rodrigues' formula (``scipy.spatial.transform.Rotation.from_rotvec``);
* :func:`log_so3_into` -- its inverse, the rotation vector (:func:`psvs_sim.geometry.theta_u`);
* :func:`kabsch_planar_into` -- the weighted rigid fit of planar model points (Kabsch/Horn);
* :func:`copy_into`, :func:`all_finite`, :func:`argmin`, :func:`sorts_before` -- the NumPy
  one-liners a kernel needs, as loops (slice assignment and fancy indexing compile far more code).

Each kernel's NumPy statement is in ``tests/test_linalg.py``, which compares the two.
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.jit import njit


@njit
def eigh3(C, e, V):
    """Eigen-decomposition of a symmetric 3x3 ``C`` (its lower triangle, as numpy.linalg.eigh
    reads): eigenvalues ``e`` ascending and orthonormal eigenvectors in the columns of ``V``.

    Cyclic Jacobi rotations (Golub & Van Loan, sym.schur2): each zeroes one off-diagonal
    element of A <- J^T A J; convergence is quadratic (a 3x3 covariance needs 3-5 sweeps),
    and Jacobi is at least as accurate as the QR algorithm, also for the small eigenvalues
    of an elongated (depth-dominated) covariance. An element too small to change either
    diagonal entry is dropped as zero; a fixed sweep limit bounds a NaN input.
    """
    a00, a11, a22 = C[0, 0], C[1, 1], C[2, 2]
    a01, a02, a12 = C[1, 0], C[2, 0], C[2, 1]
    A = np.empty((3, 3))
    A[0, 0], A[1, 1], A[2, 2] = a00, a11, a22
    A[0, 1] = A[1, 0] = a01
    A[0, 2] = A[2, 0] = a02
    A[1, 2] = A[2, 1] = a12
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(30):
        if A[0, 1] == 0.0 and A[0, 2] == 0.0 and A[1, 2] == 0.0:
            break
        for k in range(3):
            p, q, r = (0, 1, 2) if k == 0 else ((0, 2, 1) if k == 1 else (1, 2, 0))
            apq, app, aqq = A[p, q], A[p, p], A[q, q]
            g = 100.0 * abs(apq)
            if abs(app) + g == abs(app) and abs(aqq) + g == abs(aqq):
                A[p, q] = A[q, p] = 0.0  # below rounding of both diagonal entries
                continue
            theta = (aqq - app) / (2.0 * apq)
            if abs(theta) > 1e150:  # theta^2 would overflow: t ~ 1 / (2 theta)
                t = 0.5 / theta
            else:
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            A[p, p] = app - t * apq
            A[q, q] = aqq + t * apq
            A[p, q] = A[q, p] = 0.0
            arp, arq = A[r, p], A[r, q]
            A[r, p] = A[p, r] = c * arp - s * arq
            A[r, q] = A[q, r] = s * arp + c * arq
            for i in range(3):
                vip, viq = V[i, p], V[i, q]
                V[i, p] = c * vip - s * viq
                V[i, q] = s * vip + c * viq
    # ascending order (a NaN input leaves NaN everywhere whatever the order)
    i0, i1, i2 = 0, 1, 2
    if A[i1, i1] < A[i0, i0]:
        i0, i1 = i1, i0
    if A[i2, i2] < A[i1, i1]:
        i1, i2 = i2, i1
        if A[i1, i1] < A[i0, i0]:
            i0, i1 = i1, i0
    d0, d1, d2 = A[i0, i0], A[i1, i1], A[i2, i2]
    for i in range(3):
        v0, v1, v2 = V[i, i0], V[i, i1], V[i, i2]
        V[i, 0], V[i, 1], V[i, 2] = v0, v1, v2
    e[0], e[1], e[2] = d0, d1, d2


@njit
def gram(J):
    """``J J^T`` (m, m) of ``J`` (m, n): the normal matrix of the damped least-squares solves
    (control's camera twist, the IK's step), each entry summed over k in order, mirrored."""
    m, n = J.shape
    A = np.empty((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += J[i, k] * J[j, k]
            A[i, j] = A[j, i] = s
    return A


@njit
def cholesky(A):
    """Lower Cholesky factor of the symmetric matrix ``A`` and the product of its diagonal
    (``sqrt(det A)``); that product is 0 when ``A`` is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    det_root = 1.0
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return L, 0.0
        L[j, j] = np.sqrt(s)
        det_root *= L[j, j]
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return L, det_root


@njit
def cholesky_solve(L, x):
    """``y`` with ``L L^T y = x``."""
    n = L.shape[0]
    z = np.empty(n)
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * z[k]
        z[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = z[i]
        for k in range(i + 1, n):
            s -= L[k, i] * z[k]
        z[i] = s / L[i, i]
    return z


@njit
def solve_into(A, X):
    """X <- A^-1 X for A (n, n), X (n, k) by Gaussian elimination with partial pivoting
    (LAPACK's gesv, as numpy.linalg.solve/inv); A is overwritten. A singular A gives
    inf/NaN, not an exception."""
    n = A.shape[0]
    for j in range(n):
        piv, best = j, abs(A[j, j])
        for i in range(j + 1, n):
            if abs(A[i, j]) > best:
                piv, best = i, abs(A[i, j])
        if piv != j:
            for c in range(n):
                A[j, c], A[piv, c] = A[piv, c], A[j, c]
            for c in range(X.shape[1]):
                X[j, c], X[piv, c] = X[piv, c], X[j, c]
        for i in range(j + 1, n):
            f = A[i, j] / A[j, j]
            for c in range(j + 1, n):
                A[i, c] -= f * A[j, c]
            for c in range(X.shape[1]):
                X[i, c] -= f * X[j, c]
    for j in range(n - 1, -1, -1):
        for c in range(X.shape[1]):
            s = X[j, c]
            for i in range(j + 1, n):
                s -= A[j, i] * X[i, c]
            X[j, c] = s / A[j, j]


@njit
def inverse_into(H, out):
    """out <- H^-1 for H (n, n) (H is kept)."""
    A = H.copy()
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    solve_into(A, out)


@njit
def exp_so3_into(w, E):
    """Rodrigues' formula: E = exp([w]_x) = I + sin(a)/a W + 2 (sin(a/2) / a)^2 W^2.

    The half-angle form of (1 - cos a) / a^2 has no cancellation, so both coefficients are
    exact to rounding for any a > 0 however small; a = 0 (W = 0) only needs a finite
    stand-in for a.
    """
    a = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if not a > 1e-300:
        a = max(a, 1e-300)  # (NaN stays NaN, as np.maximum)
    h = math.sin(0.5 * a) / a
    c1, c2 = math.sin(a) / a, 2.0 * h * h
    x, y, z = w[0], w[1], w[2]
    # W = [w]_x; W^2 = w w^T - |w|^2 I
    E[0, 0] = 1.0 + c2 * (-y * y - z * z)
    E[1, 1] = 1.0 + c2 * (-x * x - z * z)
    E[2, 2] = 1.0 + c2 * (-x * x - y * y)
    E[0, 1] = -c1 * z + c2 * (x * y)
    E[1, 0] = c1 * z + c2 * (x * y)
    E[0, 2] = c1 * y + c2 * (x * z)
    E[2, 0] = -c1 * y + c2 * (x * z)
    E[1, 2] = -c1 * x + c2 * (y * z)
    E[2, 1] = c1 * x + c2 * (y * z)


@njit
def log_so3_into(R, w):
    """w <- the rotation vector (axis times angle in [0, pi]) of the rotation matrix ``R``,
    by :func:`psvs_sim.geometry.theta_u`'s branches: first order below 1e-6 rad, the axis
    from the symmetric part within 1e-4 rad of pi, where the antisymmetric part vanishes."""
    angle = math.acos(min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0))
    wx, wy, wz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if angle < 1e-6:
        w[0], w[1], w[2] = 0.5 * wx, 0.5 * wy, 0.5 * wz
    elif math.pi - angle > 1e-4:
        k = angle / (2.0 * math.sin(angle))
        w[0], w[1], w[2] = k * wx, k * wy, k * wz
    else:
        i = 0  # the largest diagonal entry of B = (R + I) / 2, the first of equals
        for j in range(1, 3):
            if R[j, j] > R[i, i]:
                i = j
        root = math.sqrt(max((R[i, i] + 1.0) / 2.0, 1e-300))
        ax = np.empty(3)
        for j in range(3):
            ax[j] = ((R[j, i] + (1.0 if j == i else 0.0)) / 2.0) / root
        if ax[0] * wx + ax[1] * wy + ax[2] * wz < 0:
            for j in range(3):
                ax[j] = -ax[j]
        norm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        for j in range(3):
            w[j] = angle * ax[j] / norm


@njit
def kabsch_planar_into(p, w, m, T):
    """Minimum over rigid motions of sum_k w_k |p_k - R m_k - t|^2 (returned) and its T
    (written into ``T`` (4, 4)), for points ``p`` (3, 3), weights ``w`` (3,) and PLANAR model
    points ``m`` (3, 3) (z = 0, as :class:`LedTarget`'s), in closed form.

    With centred points p'_k, m'_k (weighted centroids; t maps one onto the other) the
    model's z = 0 leaves only R's first two columns A (3x2, orthonormal) in play: A
    maximises tr(A^T B), B = sum_k w_k p'_k m'_k^T (3x2), so A is B's polar factor
    B (B^T B)^-1/2 and the maximum is B's nuclear norm sqrt(tr S + 2 sqrt(det S)),
    S = B^T B (the 2x2 square root (S + sqrt(det S) I) / that norm); R = [A, a_1 x a_2]
    is a rotation whatever B, so no reflection case. A (near-)collinear measured triangle
    has a singular S: its bound is still exact and finite, and its rotation comes from
    B's SVD (:func:`polar_factor_singular`; any polar factor is optimal there).
    """
    ws = w[0] + w[1] + w[2]
    wn0, wn1, wn2 = w[0] / ws, w[1] / ws, w[2] / ws
    pb = np.empty(3)  # weighted centroids
    for i in range(3):
        pb[i] = wn0 * p[0, i] + wn1 * p[1, i] + wn2 * p[2, i]
    mb0 = wn0 * m[0, 0] + wn1 * m[1, 0] + wn2 * m[2, 0]
    mb1 = wn0 * m[0, 1] + wn1 * m[1, 1] + wn2 * m[2, 1]
    B = np.zeros((3, 2))
    sp, sm = 0.0, 0.0  # sum_k w_k |p'_k|^2, sum_k w_k |m'_k|^2
    for k in range(3):
        mc0, mc1 = m[k, 0] - mb0, m[k, 1] - mb1
        sm += mc0 * mc0 * w[k] + mc1 * mc1 * w[k]
        for i in range(3):
            pc = p[k, i] - pb[i]
            pw = pc * w[k]
            sp += pw * pc
            B[i, 0] += pw * mc0
            B[i, 1] += pw * mc1
    x0, y0, z0, x1, y1, z1 = B[0, 0], B[1, 0], B[2, 0], B[0, 1], B[1, 1], B[2, 1]  # b_0, b_1
    S00, S01, S11 = x0 * x0 + y0 * y0 + z0 * z0, x0 * x1 + y0 * y1 + z0 * z1, x1 * x1 + y1 * y1 + z1 * z1
    c0, c1, c2 = y0 * z1 - z0 * y1, z0 * x1 - x0 * z1, x0 * y1 - y0 * x1  # b_0 x b_1
    sq = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)  # sqrt(det S) = sigma_1 sigma_2 = |b_0 x b_1|: no cancellation
    tr = S00 + S11
    nuc = math.sqrt(tr + 2.0 * sq)  # sigma_1 + sigma_2
    bound = sp + sm - 2.0 * nuc
    if bound < 0.0:
        bound = 0.0
    for i in range(4):
        for j in range(4):
            T[i, j] = 0.0
    if sq > 1e-6 * tr:
        # A = B (S + sq I)^-1 nuc = B adj(S + sq I) / (sq nuc), adj(S + sq I) = (tr + sq) I - S;
        # det of that 2x2 factor is 1 / sq, so a_0 x a_1 = (b_0 x b_1) / sq
        d, sqd = max(sq * nuc, 1e-300), max(sq, 1e-300)
        for i in range(3):
            T[i, 0] = (B[i, 0] * (tr + sq - S00) - B[i, 1] * S01) / d
            T[i, 1] = (B[i, 1] * (tr + sq - S11) - B[i, 0] * S01) / d
        T[0, 2], T[1, 2], T[2, 2] = c0 / sqd, c1 / sqd, c2 / sqd
    else:  # sigma_2 / sigma_1 below ~1e-6 (or NaN)
        polar_factor_singular(B, S00, S01, S11, T)
    for i in range(3):  # model centroid onto the measured one
        T[i, 3] = pb[i] - (T[i, 0] * mb0 + T[i, 1] * mb1)
    T[3, 3] = 1.0
    return bound


@njit
def polar_factor_singular(B, S00, S01, S11, T):
    """T[:3, :3] <- [A, a_0 x a_1] for a polar factor A = U V^T of B = U diag(sigma) V^T
    (3x2) when sigma_2 << sigma_1, from the SVD in closed form: V = [v_1, v_2] are the
    eigenvectors of S = B^T B (angle phi = atan2(2 S_01, S_00 - S_11) / 2, well conditioned
    with the gap sigma_1^2 - sigma_2^2), u_1 = B v_1 / sigma_1, u_2 = B v_2 orthogonalised
    against u_1 and normalised (the direction of sigma_2 u_2 to the same relative accuracy
    as LAPACK's), or any unit vector normal to u_1 when B v_2 vanishes (then every choice
    is optimal). B = 0 gives the identity, as the SVD."""
    if not all_finite(B):
        for i in range(3):
            for j in range(3):
                T[i, j] = np.nan
        return
    phi = 0.5 * math.atan2(2.0 * S01, S00 - S11)
    c, s = math.cos(phi), math.sin(phi)
    u1, u2 = np.empty(3), np.empty(3)
    for i in range(3):
        u1[i] = B[i, 0] * c + B[i, 1] * s
        u2[i] = B[i, 1] * c - B[i, 0] * s
    n1 = math.sqrt(u1[0] * u1[0] + u1[1] * u1[1] + u1[2] * u1[2])
    if n1 > 0.0:
        for i in range(3):
            u1[i] /= n1
    else:
        u1[0], u1[1], u1[2] = 1.0, 0.0, 0.0
    n2 = orthogonalise(u2, u1)
    if not n2 > 0.0:  # B v_2 = 0: the axis least along u_1, made normal to it
        j = 0
        for i in range(1, 3):
            if abs(u1[i]) < abs(u1[j]):
                j = i
        u2[0], u2[1], u2[2] = 0.0, 0.0, 0.0
        u2[j] = 1.0
        n2 = orthogonalise(u2, u1)
    for i in range(3):
        u2[i] /= n2
    for i in range(3):  # A = u_1 v_1^T + u_2 v_2^T
        T[i, 0] = u1[i] * c - u2[i] * s
        T[i, 1] = u1[i] * s + u2[i] * c
    T[0, 2] = T[1, 0] * T[2, 1] - T[2, 0] * T[1, 1]
    T[1, 2] = T[2, 0] * T[0, 1] - T[0, 0] * T[2, 1]
    T[2, 2] = T[0, 0] * T[1, 1] - T[1, 0] * T[0, 1]


@njit
def orthogonalise(x, u):
    """x <- x minus its component along the unit vector u (twice: classical Gram-Schmidt
    keeps orthogonality to rounding only when repeated); returns |x|."""
    for _ in range(2):
        d = u[0] * x[0] + u[1] * x[1] + u[2] * x[2]
        for i in range(3):
            x[i] -= d * u[i]
    return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


@njit
def copy_into(src, dst):
    """dst <- src for C-contiguous arrays of one size (a loop: NumPy-style slice assignment
    compiles a shape check with its error message each time, seconds of compile time)."""
    s, d = src.reshape(src.size), dst.reshape(dst.size)
    for i in range(s.size):
        d[i] = s[i]


@njit
def all_finite(a):
    """No NaN or inf in the C-contiguous array ``a``."""
    x = a.reshape(a.size)
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@njit
def argmin(x):
    """Index of the smallest entry, the first NaN if any (np.argmin)."""
    best = 0
    for i in range(1, x.shape[0]):
        if x[best] != x[best]:
            break
        if x[i] < x[best] or x[i] != x[i]:
            best = i
    return best


@njit
def sorts_before(a, b):
    """a sorts before b in np.sort (NaN last)."""
    return a < b or (b != b and a == a)
