"""Small dense linear algebra in preallocated buffers, compiled, no allocation and no LAPACK
call (for matrices of a few rows and at most a few dozen columns, LAPACK's copies,
allocations and workspace queries cost more than the arithmetic): the orthogonal projector
onto the row space of a matrix, its singular values and its minimum-norm least-squares
solution.

**Householder QR of X^T** (m <= n): ``X^T = Q R``, Q (n x m) with orthonormal columns, R
(m x m) upper triangular, ``H_k = I - tau_k v_k v_k^T`` (Golub & Van Loan, Alg. 5.2.1). The
singular values of R are those of X, so ``sqrt(det(X X^T)) = prod |R_kk|``, and
``sigma_max / sigma_min <= ||R||_F ||R^{-1}||_F``: when that bound is below ``1 / rcond``
every singular value exceeds ``rcond`` times the largest, X has full row rank and
``X^+ X = Q Q^T`` (:func:`subtract_row_space_qr`). When it is not, the rank is decided from
the singular values (below).

**One-sided Jacobi SVD** (Hestenes 1958; Demmel & Veselic 1992): the rows of a p x L matrix
G are rotated in pairs, ``[g_i; g_j] <- [c -s; s c] [g_i; g_j]``, with
``t = s / c = sign(zeta) / (|zeta| + sqrt(1 + zeta^2))``, ``zeta = (b - a) / (2 g)``,
``a = |g_i|^2``, ``b = |g_j|^2``, ``g = g_i . g_j``, which makes the pair orthogonal; cyclic
sweeps over all pairs until every pair has ``|g_i . g_j| <= L eps |g_i| |g_j|``. Then
``G = W^T G_0`` with W orthogonal (the product of the rotations) and the rows of G are
orthogonal: ``G = diag(s) Q^T`` with the singular values s = the row norms. It is
backward stable and gives small singular values to high relative accuracy, which the
rank cut-offs rely on (an eigen-decomposition of ``X X^T`` would not: it resolves singular
values only down to ``sqrt(eps)`` times the largest). For an m x n matrix
``X = U diag(s) V^T`` (p = min(m, n)):

* m <= n ("wide"): G_0 = X; the rows of G are ``s_i v_i^T`` and, when accumulated, the rows
  of W^T are ``u_i^T`` (W starts as the identity and gets the same rotations);
* m > n: G_0 = X^T; the rows of G are ``s_i u_i^T`` and the rows of W^T are ``v_i^T``
  (always accumulated); the m - n singular values beyond n are exact zeros.

The rows of G are then divided by s_i (rows with s_i = 0 are left as they are), so that
the work space holds unit singular vectors: (V^T, U^T) when wide, (U^T, V^T) when not. The
singular values are in the order of the rows, not sorted.

Work spaces: :func:`qr_work_size` and :func:`svd_work_size` values; ``s`` has m entries.
"""

from __future__ import annotations

import numpy as np

from ikbench.problems.compiled import EPS, inline, jit

MAX_SWEEPS = 60  # convergence is quadratic: 5-8 sweeps for a 6 x 9 matrix


def svd_work_size(m: int, n: int) -> int:
    """Values of work space :func:`jacobi_svd` needs for m x n matrices (G and W^T)."""
    return m * n + min(m, n) ** 2


@inline
def _rotate_rows(M, i, j, c, s):
    """Rows i, j of M <- [c -s; s c] [row i; row j]."""
    for k in range(M.shape[1]):
        a, b = M[i, k], M[j, k]
        M[i, k] = c * a - s * b
        M[j, k] = s * a + c * b


@inline
def _tangent(alpha, beta, gamma):
    """t = tan(theta) of the rotation that makes rows with |g_i|^2 = alpha, |g_j|^2 = beta,
    g_i . g_j = gamma orthogonal: the root of t^2 + 2 zeta t - 1 = 0 with |t| <= 1."""
    zeta = (beta - alpha) / (2.0 * gamma)
    if abs(zeta) > 1e150:  # zeta^2 would overflow; t = 1 / (2 zeta) to full precision
        return 0.5 / zeta
    return np.sign(zeta) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta)) if zeta != 0.0 else 1.0


@jit
def orthogonalize_rows(G, Wt, accumulate):
    """Cyclic one-sided Jacobi on the rows of G (p x L) until they are pairwise orthogonal to
    ``L eps`` (relative); the same rotations are applied to the rows of Wt (p x k) if
    ``accumulate``. Returns the number of sweeps (MAX_SWEEPS + 1 if not converged)."""
    p, length = G.shape
    tol = length * EPS
    for sweep in range(MAX_SWEEPS):
        rotated = False
        for i in range(p - 1):
            for j in range(i + 1, p):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for k in range(length):
                    alpha += G[i, k] * G[i, k]
                    beta += G[j, k] * G[j, k]
                    gamma += G[i, k] * G[j, k]
                if abs(gamma) <= tol * np.sqrt(alpha) * np.sqrt(beta):
                    continue  # also when a row is zero
                rotated = True
                t = _tangent(alpha, beta, gamma)
                c = 1.0 / np.sqrt(1.0 + t * t)
                _rotate_rows(G, i, j, c, c * t)
                if accumulate:
                    _rotate_rows(Wt, i, j, c, c * t)
        if not rotated:
            return sweep + 1
    return MAX_SWEEPS + 1


@inline
def _factors(m, n, work):
    """The views (G, W^T) of the work space for an m x n matrix (see the module docstring)."""
    p, length = min(m, n), max(m, n)
    G = work[: p * length].reshape((p, length))
    Wt = work[p * length : p * length + p * p].reshape((p, p))
    return G, Wt


@jit
def jacobi_svd(X, work, s, with_u):
    """Singular values of the m x n X into ``s`` (m values: min(m, n) row norms, then zeros)
    and its factors into ``work`` (:func:`svd_work_size` values). The left singular vectors
    of a wide X (m <= n) are accumulated only if ``with_u`` (needed by
    :func:`min_norm_solve`, not by :func:`subtract_row_space`)."""
    m, n = X.shape
    G, Wt = _factors(m, n, work)
    p = G.shape[0]
    wide = m <= n
    for i in range(p):
        for k in range(G.shape[1]):
            G[i, k] = X[i, k] if wide else X[k, i]
    accumulate = with_u or not wide
    if accumulate:
        for i in range(p):
            for k in range(p):
                Wt[i, k] = 1.0 if i == k else 0.0
    orthogonalize_rows(G, Wt, accumulate)
    for i in range(m):
        s[i] = 0.0
    for i in range(p):
        total = 0.0
        for k in range(G.shape[1]):
            total += G[i, k] * G[i, k]
        s[i] = np.sqrt(total)
        if s[i] > 0.0:
            inverse = 1.0 / s[i]
            for k in range(G.shape[1]):
                G[i, k] *= inverse


@inline
def _largest(s, p):
    largest = 0.0
    for i in range(p):
        largest = max(largest, s[i])
    return largest


@jit
def subtract_row_space(P, m, n, work, s, rcond):
    """``P <- P - V_r V_r^T`` after :func:`jacobi_svd` of an m x n X: V_r the right singular
    vectors whose singular value exceeds ``rcond`` times the largest (none if X = 0).
    P (n x n) stays exactly symmetric if it is."""
    G, Wt = _factors(m, n, work)
    V = G if m <= n else Wt  # rows v_i^T
    p = G.shape[0]
    cut = rcond * _largest(s, p)
    if cut == 0.0:
        return
    for a in range(n):
        for b in range(a + 1):
            total = 0.0
            for i in range(p):
                if s[i] > cut:
                    total += V[i, a] * V[i, b]
            P[a, b] -= total
            if b != a:
                P[b, a] -= total


@jit
def min_norm_solve(m, n, work, s, y, out):
    """``out = X^+ y = sum_i v_i (u_i . y) / s_i`` over the singular values above ``eps``
    times the largest (the minimum-norm least-squares solution, as LAPACK gelsd with its
    default cut-off), after :func:`jacobi_svd` of the m x n X with ``with_u``."""
    G, Wt = _factors(m, n, work)
    U, V = (Wt, G) if m <= n else (G, Wt)  # rows u_i^T (m values), v_i^T (n values)
    p = G.shape[0]
    cut = EPS * _largest(s, p)
    for k in range(n):
        out[k] = 0.0
    for i in range(p):
        if not s[i] > cut:
            continue
        coefficient = 0.0
        for r in range(m):
            coefficient += U[i, r] * y[r]
        coefficient /= s[i]
        for k in range(n):
            out[k] += coefficient * V[i, k]


def qr_work_size(m: int, n: int) -> int:
    """Values of float work space :func:`householder_qr` needs for an m x n X (m <= n): the
    Householder vectors and R, Q^T, R's diagonal, the taus and a column. (It also takes an
    int work space of n values, the coordinate order.)"""
    return 2 * m * n + 3 * m


@inline
def _qr_factors(m, n, work):
    """Views of the QR work space: H (m x n: row k holds v_k on the coordinates
    order[k:], and R[i, k] = H[k, order[i]] for i < k), Q^T (m x n), diag(R), tau, a column
    of m values."""
    H = work[: m * n].reshape((m, n))
    Qt = work[m * n : 2 * m * n].reshape((m, n))
    base = 2 * m * n
    return H, Qt, work[base : base + m], work[base + m : base + 2 * m], work[base + 2 * m :]


@jit
def householder_qr(X, work, order):
    """``Pi X^T = Q R`` by Householder reflections for an m x n X with m <= n; Q is not formed
    (see :func:`subtract_row_space_qr`). The columns of X^T are the rows of X, so X's rows
    are reflected instead of a transposed copy.

    Step k reflects onto the remaining coordinate (joint) where row k is largest, the
    permutation Pi recorded in ``order`` (n ints): Householder QR is backward stable under
    any row order of X^T, and a coordinate where every row of X is exactly zero (a clamped
    joint's zeroed column) is never the reflection axis, so it stays exactly zero in Q and
    in the projector, as it does in the exact result."""
    m, n = X.shape
    H, _, rdiag, tau, _ = _qr_factors(m, n, work)
    for i in range(m):
        for c in range(n):
            H[i, c] = X[i, c]
    for c in range(n):
        order[c] = c
    for k in range(m):
        best, norm_sq = k, 0.0
        for j in range(k, n):
            value = H[k, order[j]]
            norm_sq += value * value
            if abs(value) > abs(H[k, order[best]]):
                best = j
        order[k], order[best] = order[best], order[k]
        sigma = np.sqrt(norm_sq)
        if sigma == 0.0:  # nothing left of row k: H_k = I, R_kk = 0
            rdiag[k], tau[k] = 0.0, 0.0
            continue
        axis = order[k]
        alpha = -sigma if H[k, axis] >= 0.0 else sigma  # H_k x = alpha e_axis
        tau[k] = 1.0 / (sigma * (sigma + abs(H[k, axis])))  # 2 / (v^T v)
        H[k, axis] -= alpha  # v_k = x - alpha e_axis, no cancellation
        rdiag[k] = alpha
        for j in range(k + 1, m):
            w = 0.0
            for c in range(k, n):
                w += H[k, order[c]] * H[j, order[c]]
            w *= tau[k]
            for c in range(k, n):
                H[j, order[c]] -= w * H[k, order[c]]


@jit
def qr_abs_det(m, n, work, scale):
    """``prod (|R_kk| / scale) = sqrt(det(X X^T)) / scale^m`` after :func:`householder_qr`
    (the product of the singular values of X over scale^m, without overflow)."""
    _, _, rdiag, _, _ = _qr_factors(m, n, work)
    total = 1.0
    for k in range(m):
        total *= abs(rdiag[k]) / scale
    return total


@jit
def qr_certifies_rank(m, n, work, order, rcond):
    """True if ``||R||_F ||R^{-1}||_F < 1 / rcond`` after :func:`householder_qr`, which proves
    that every singular value of X exceeds ``rcond`` times the largest. False (inconclusive)
    otherwise, also for a singular R or values that are not finite."""
    H, _, rdiag, _, z = _qr_factors(m, n, work)
    norm_sq, inverse_sq = 0.0, 0.0
    for j in range(m):
        if rdiag[j] == 0.0:
            return False
        norm_sq += rdiag[j] * rdiag[j]
        for i in range(j):
            norm_sq += H[j, order[i]] * H[j, order[i]]  # R[i, j]
        for i in range(j, -1, -1):  # z = R^{-1} e_j: column j of R^{-1}
            total = 1.0 if i == j else 0.0
            for c in range(i + 1, j + 1):
                total -= H[c, order[i]] * z[c]
            z[i] = total / rdiag[i]
            inverse_sq += z[i] * z[i]
    return np.sqrt(norm_sq) * np.sqrt(inverse_sq) * rcond < 1.0


@jit
def subtract_row_space_qr(P, m, n, work, order):
    """``P <- P - Q Q^T`` after :func:`householder_qr` (= ``P - X^+ X`` when X has full row
    rank, see :func:`qr_certifies_rank`), ``Q = H_0 ... H_{m-1} [e_order[0] ... e_order[m-1]]``
    formed backwards; P (n x n) stays exactly symmetric if it is."""
    H, Qt, _, tau, _ = _qr_factors(m, n, work)
    for i in range(m):
        for c in range(n):
            Qt[i, c] = 0.0
        Qt[i, order[i]] = 1.0
    for k in range(m - 1, -1, -1):
        for i in range(k, m):  # rows i < k are still e_order[i], which H_k leaves alone
            w = 0.0
            for c in range(k, n):
                w += H[k, order[c]] * Qt[i, order[c]]
            w *= tau[k]
            for c in range(k, n):
                Qt[i, order[c]] -= w * H[k, order[c]]
    for a in range(n):
        for b in range(a + 1):
            total = 0.0
            for i in range(m):
                total += Qt[i, a] * Qt[i, b]
            P[a, b] -= total
            if b != a:
                P[b, a] -= total
