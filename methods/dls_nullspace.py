"""``dls_nullspace``: damped-least-squares task priority by null-space projection.

Velocity-level task-priority IK, iterated to a position solution ``q <- q + gamma dq``
under the common stopping rule (:func:`ikbench.methods.iterate`). Every level l works on its
spring-weighted rows ``A_l = W_l J_l``, ``b_l = W_l e_l`` with ``W_l = diag(sqrt(K))``
(:mod:`ikbench.methods.numerics.weighted_levels`), so each level's least-squares problem
is its spring energy V_l (Eq. 20).

Damped pseudo-inverse (Nakamura & Hanafusa 1986; Wampler 1986):
``X^# y = X^T (X X^T + lambda^2 I)^{-1} y``, computed with a Cholesky factorization
(compiled, in place), never an explicit inverse; when ``lambda = 0`` and ``X X^T`` is
singular the minimum-norm least-squares solution (a one-sided Jacobi SVD, the cut-off of
LAPACK ``gelsd``) is used instead.

``variant="siciliano"`` -- the recursive form of Siciliano & Slotine (1991), any number
of levels::

    dq_0 = A_0^# b_0
    dq_l = dq_{l-1} + (A_l P_{l-1})^# (b_l - A_l dq_{l-1})
    P_l  = P_{l-1} - (A_l P_{l-1})^+ (A_l P_{l-1}),   P_{-1} = I

``variant="chiaverini"`` -- the singularity-robust form of Chiaverini (1997), where a
lower level does not compensate the higher levels' motion and uses its own (unprojected)
damped inverse: ``dq = sum_l P_{l-1} A_l^# b_l`` (two levels:
``dq = J_1^# e_1 + (I - J_1^+ J_1) J_2^# e_2``).

``P_l`` is the exact orthogonal projector onto the null space of the stacked levels
0..l (the recursive update of Baerlocher & Boulic 2004 is exact for orthogonal
projectors); ``(A_l P_{l-1})^+ (A_l P_{l-1})`` is ``V_r V_r^T``, with singular values
below ``RANK_RCOND`` times the largest treated as zero: ``Q Q^T`` from a Householder QR of
``X^T`` when its R proves full row rank, else from a one-sided Jacobi SVD
(:mod:`ikbench.methods.numerics.small_linalg`: no LAPACK call, no allocation; the QR
reflects onto the largest remaining joint coordinate, so the zeroed column of a clamped
joint stays exactly zero in P and the joint gets no motion from a lower level). Only the
task inverses are damped. The whole iteration after Pinocchio's pass is one compiled call,
:func:`dls_iteration`.

Damping rules (``damping_rule``), applied per level to the matrix being inverted
(``X = A_l P_{l-1}`` or ``A_l``), with ``lambda_max^2 = damping_factor * delta`` (delta =
the problem's damping constant of Eq. 38) and ``eps = threshold * lambda_max``:

* ``fixed``: ``lambda^2 = lambda_max^2``;
* ``manipulability`` (Nakamura & Hanafusa 1986): ``w = sqrt(det(X X^T))``,
  ``lambda = lambda_max (1 - w / w_0)^2`` for ``w < w_0``, else 0, with ``w_0 = eps^m``
  (the manipulability of an m-row task whose singular values all equal eps);
* ``sigma_min`` (Chiaverini 1997): ``lambda^2 = (1 - (sigma_min / eps)^2) lambda_max^2``
  for ``sigma_min < eps``, else 0;
* ``energy`` (default; the Levenberg-Marquardt damping of Sugihara 2011, which is Eq. 26's
  ``V/2 + delta``): ``lambda^2 = lambda_max^2 + V_l / 2`` with V_l the level's energy.

Units: lambda^2 is in the problem's energy unit per rad^2. It is given as a multiple of
delta, which scales with L^2 K_f (Eq. 38), so that one default suits robots in mm and in m;
``damping_factor`` and ``threshold`` are dimensionless; ``max_step`` is in rad.

Defaults ``damping_rule = "energy"``, ``damping_factor = 1``, chosen by measurement
(docs/baselines.md): ``fixed`` with ``lambda^2 = delta`` oscillates on paper tests 1, 3, 4
(no convergence in 1000 iterations); ``fixed`` with 30-100 delta, and the adaptive
``manipulability``/``sigma_min`` rules, converge on the paper tests but leave the lower
level of reachable two-level problems creeping for hundreds of iterations; ``energy``
converges on both. Without joint limits the default iterates coincide with ``hqp``'s (the
same damped lexicographic least squares), which the tests check.
"""

from __future__ import annotations

import numpy as np

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.compiled import CompiledMethod, CompiledSolver, Segments
from ikbench.methods.framework.driver import (
    CONTINUE,
    DQ,
    N_LOOP_SLOTS,
    begin_iteration,
    end_iteration,
)
from ikbench.methods.framework.interface import EVERY_SUITE, FigureStyle, MethodInfo, Parameter
from ikbench.methods.numerics.damped_step import cholesky_solve
from ikbench.methods.numerics.small_linalg import (
    householder_qr,
    jacobi_svd,
    min_norm_solve,
    qr_abs_det,
    qr_certifies_rank,
    qr_work_size,
    subtract_row_space,
    subtract_row_space_qr,
    svd_work_size,
)
from ikbench.problems import Problem, TaskStack
from ikbench.problems.compiled import fseg, inline, iseg, jit
from ikbench.problems.kinematics import DIMS, LEVEL_ENERGY, E, J

NUMERIC_PARAMETERS = ("damping_factor", "threshold", "gain", "max_step")
RANK_RCOND = 1e-10  # relative singular-value cut-off of the null-space projectors
RULES = ("fixed", "manipulability", "sigma_min", "energy")  # codes 0-3 in the kernel
FIXED, MANIPULABILITY, SIGMA_MIN, ENERGY = range(4)

# Slots of the method's own segments. PARAMS: lambda_max^2, eps, gain, max_step; FLAGS:
# rule code, Chiaverini variant; LEVEL_PTR/LEVEL_ROWS/SQRT_SPRING: each level's weighted rows
# (CSR-style) and sqrt(K) of them; then the work spaces.
PARAMS, FLAGS, LEVEL_PTR, LEVEL_ROWS, SQRT_SPRING, PROJECTOR, WORK = range(
    N_LOOP_SLOTS, N_LOOP_SLOTS + 7
)
QR_WORK, QR_ORDER, SVD_WORK, SINGULAR = range(N_LOOP_SLOTS + 7, N_LOOP_SLOTS + 11)


@inline
def _product(A, B, out):
    """out = A B (explicit loops; small matrices)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            s = 0.0
            for k in range(A.shape[1]):
                s += A[i, k] * B[k, j]
            out[i, j] = s


@jit
def cholesky_damped_solve(X, y, lambda_sq, gram, z, out):
    """``out = X^T (X X^T + lambda^2 I)^{-1} y`` by an in-place Cholesky; False, out
    untouched, if ``X X^T + lambda^2 I`` is not positive definite. ``gram``: m*m work, ``z``:
    m work."""
    m, n = X.shape
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += X[i, k] * X[j, k]
            gram[i * m + j] = s
        gram[i * m + i] += lambda_sq
        z[i] = y[i]
    if not cholesky_solve(gram, m, z):
        return False
    for k in range(n):
        s = 0.0
        for i in range(m):
            s += X[i, k] * z[i]
        out[k] = s
    return True


@jit
def damped_solve(X, y, lambda_sq, gram, z, svd_work, s, out):
    """``out = X^# y`` (:func:`cholesky_damped_solve`), or the minimum-norm least-squares
    solution ``X^+ y`` (Jacobi SVD) if ``X X^T + lambda^2 I`` is not positive definite.
    Returns True if the SVD of X was computed (it is then in ``svd_work`` and ``s``)."""
    if cholesky_damped_solve(X, y, lambda_sq, gram, z, out):
        return False
    m, n = X.shape
    jacobi_svd(X, svd_work, s, True)
    min_norm_solve(m, n, svd_work, s, y, out)
    return True


@jit
def damping_sq(X, rule, lambda_max_sq, eps, qr_work, order, svd_work, s):
    """lambda^2 for the matrix X under the rule code (see the module docstring); the
    singular values of an m x n X are all m of them, zeros when m > n. Returns
    (lambda^2, whether the SVD of X was computed into ``svd_work`` and ``s``)."""
    m, n = X.shape
    if rule == FIXED or rule == ENERGY:
        return lambda_max_sq, False
    if m > n:  # sigma_min = 0 and w = 0: full damping, no decomposition needed
        return lambda_max_sq, False
    if rule == SIGMA_MIN:
        jacobi_svd(X, svd_work, s, False)
        sigma_min = np.inf
        for i in range(m):
            sigma_min = min(sigma_min, s[i])
        damping = (1.0 - (sigma_min / eps) ** 2) * lambda_max_sq if sigma_min < eps else 0.0
        return damping, True
    # manipulability: w / w_0 = prod(s_i / eps) = prod(|R_kk| / eps), R from X^T = Q R
    householder_qr(X, qr_work, order)
    ratio = qr_abs_det(m, n, qr_work, eps)
    return (lambda_max_sq * (1.0 - ratio) ** 4 if ratio < 1.0 else 0.0), False


@jit
def project_out(P, X, qr_work, order, svd_work, s, have_svd):
    """``P <- P - X^+ X`` in place, X = A P (the exact orthogonal projector update; the
    singular values of X below ``RANK_RCOND`` times the largest count as zero): ``Q Q^T``
    from the Householder QR of X^T when it certifies full row rank, else from the Jacobi SVD
    (reused if ``have_svd``)."""
    m, n = X.shape
    if m == 0:
        return
    if m <= n and not have_svd:
        householder_qr(X, qr_work, order)
        if qr_certifies_rank(m, n, qr_work, order, RANK_RCOND):
            subtract_row_space_qr(P, m, n, qr_work, order)
            return
    if not have_svd:
        jacobi_svd(X, svd_work, s, False)
    subtract_row_space(P, m, n, svd_work, s, RANK_RCOND)


@jit
def dls_iteration(sf, si, mf, mi):
    """Iteration k of damped least squares with null-space priority after Pinocchio's pass:
    the Siciliano-Slotine recursion (or Chiaverini's form) over the levels, ``gamma dq``
    capped at ``max_step``. Returns a status code."""
    status = begin_iteration(sf, si, mf, mi)
    if status != CONTINUE:
        return status
    dims = iseg(si, DIMS)
    m, n = dims[0], dims[1]
    jacobian, e = fseg(sf, si, J).reshape((m, n)), fseg(sf, si, E)
    level_energy = fseg(sf, si, LEVEL_ENERGY)
    lambda_max_sq, eps, gain, max_step = fseg(mf, mi, PARAMS)[:4]
    rule, chiaverini = iseg(mi, FLAGS)[0], iseg(mi, FLAGS)[1]
    ptr, rows, weights = iseg(mi, LEVEL_PTR), iseg(mi, LEVEL_ROWS), fseg(mf, mi, SQRT_SPRING)
    P, dq, work = fseg(mf, mi, PROJECTOR).reshape((n, n)), fseg(mf, mi, DQ), fseg(mf, mi, WORK)
    qr_work, order = fseg(mf, mi, QR_WORK), iseg(mi, QR_ORDER)
    svd_work, s = fseg(mf, mi, SVD_WORK), fseg(mf, mi, SINGULAR)
    P[:, :] = 0.0
    for j in range(n):
        P[j, j] = 1.0
    dq[:] = 0.0
    projected = False  # P = I until the first projection: then X = A P = A exactly
    n_levels = ptr.size - 1
    for level in range(n_levels):
        start, size = ptr[level], ptr[level + 1] - ptr[level]
        if size == 0:
            continue
        A = work[: size * n].reshape((size, n))
        X = work[m * n : m * n + size * n].reshape((size, n)) if projected else A
        b, solution = work[2 * m * n : 2 * m * n + size], work[2 * m * n + m : 2 * m * n + m + n]
        z, gram = work[2 * m * n + m + n : 2 * m * n + 2 * m + n], work[2 * m * n + 2 * m + n :]
        for i in range(size):
            r, w = rows[start + i], weights[start + i]
            for c in range(n):
                A[i, c] = jacobian[r, c] * w
            b[i] = e[r] * w
        if projected:
            _product(A, P, X)  # A_l P_{l-1}
        if not chiaverini:
            for i in range(size):
                total = 0.0
                for c in range(n):
                    total += A[i, c] * dq[c]
                b[i] -= total
        inverted = A if chiaverini else X  # the matrix the level's damped inverse is of
        lambda_sq, have_svd = damping_sq(
            inverted, rule, lambda_max_sq, eps, qr_work, order, svd_work, s
        )
        if rule == ENERGY:
            lambda_sq += 0.5 * level_energy[level]
        solved_by_svd = damped_solve(inverted, b, lambda_sq, gram, z, svd_work, s, solution)
        have_svd = have_svd or solved_by_svd
        if chiaverini:
            for a in range(n):
                total = 0.0
                for c in range(n):
                    total += P[a, c] * solution[c]
                dq[a] += total
        else:
            for a in range(n):
                dq[a] += solution[a]
        if level < n_levels - 1:
            project_out(
                P, X, qr_work, order, svd_work, s, have_svd and (not chiaverini or not projected)
            )
            projected = True
    _cap_step(dq, gain, max_step)
    return end_iteration(sf, si, mf, mi)


@inline
def _cap_step(delta_q, gain, max_step):
    """delta_q <- gain delta_q, scaled so that its largest joint step is at most max_step
    (rad or length unit; 0 = no cap), the direction kept."""
    largest = 0.0
    for j in range(delta_q.size):
        delta_q[j] = gain * delta_q[j]
        largest = max(largest, abs(delta_q[j]))
    if max_step > 0.0 and largest > max_step:
        for j in range(delta_q.size):
            delta_q[j] *= max_step / largest


def damping_scale(params: dict, damping: float) -> tuple[float, float]:
    """``lambda_max^2 = damping_factor * delta`` (energy unit per rad^2) and
    ``eps = threshold * lambda_max`` for the problem's delta ``damping`` (Eq. 38)."""
    lambda_max_sq = float(params["damping_factor"]) * damping
    return lambda_max_sq, float(params["threshold"]) * np.sqrt(lambda_max_sq)


def dls_segments(problem: Problem, stack: TaskStack, params: dict) -> list:
    """The method's segments: parameters, each level's weighted rows (spring > 0) and their
    sqrt(K), the projector and the work space."""
    values = {k: float(params[k]) for k in NUMERIC_PARAMETERS}
    lambda_max_sq, eps = damping_scale(params, problem.damping)
    weighted = stack.spring > 0.0
    rows = [np.flatnonzero((stack.row_level == lv) & weighted) for lv in range(problem.n_levels)]
    m, n = stack.n_rows, problem.robot.nv
    return [
        (PARAMS, np.array([lambda_max_sq, eps, values["gain"], values["max_step"]])),
        (FLAGS, np.array([RULES.index(params["damping_rule"]), params["variant"] == "chiaverini"])),
        (LEVEL_PTR, np.cumsum([0] + [r.size for r in rows]).astype(np.int64)),
        (LEVEL_ROWS, np.concatenate([*rows, np.zeros(0, dtype=np.int64)]).astype(np.int64)),
        (SQRT_SPRING, np.sqrt(stack.spring[np.concatenate([*rows, np.zeros(0, dtype=int)])])),
        (PROJECTOR, np.zeros(n * n)),
        (WORK, np.zeros(2 * m * n + 2 * m + n + m * m)),
        (QR_WORK, np.zeros(qr_work_size(m, n))),
        (QR_ORDER, np.zeros(n, dtype=np.int64)),
        (SVD_WORK, np.zeros(svd_work_size(m, n))),
        (SINGULAR, np.zeros(m)),
    ]


class DlsNullspace(CompiledMethod):
    """Damped least squares with null-space task priority (Siciliano-Slotine / Chiaverini)."""

    name = "dls_nullspace"
    description = "damped least squares, null-space priority (Siciliano-Slotine 1991)"
    info = MethodInfo(
        role="baseline",
        rank=40,
        suites=(EVERY_SUITE,),
        style=FigureStyle("#009E73", "^", "-"),
        compiled=True,
        speed_goal=5.0,
    )
    capabilities = Capabilities(priorities="strict")
    parameters = {
        "variant": Parameter(
            "siciliano",
            "priority form: recursive Siciliano-Slotine or Chiaverini's singularity-robust",
            ("siciliano", "chiaverini"),
        ),
        "damping_rule": Parameter(
            "energy",
            "lambda rule: fixed, Nakamura w, Chiaverini sigma_min, or fixed + V_l/2 (Eq. 26)",
            ("fixed", "manipulability", "sigma_min", "energy"),
        ),
        "damping_factor": Parameter(
            1.0,
            "lambda^2 (fixed) or lambda_max^2 (adaptive rules) in units of delta (Eq. 38)",
            minimum=0.0,
        ),
        "threshold": Parameter(
            1.0,
            "eps / lambda_max, where the adaptive rules start damping (unitless)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "gain": Parameter(
            1.0, "step gain gamma of q <- q + gamma dq", minimum=0.0, exclusive_minimum=True
        ),
        "max_step": Parameter(0.0, "cap on the largest joint step, rad; 0 = no cap", minimum=0.0),
    }

    kernel = staticmethod(dls_iteration)

    def method_segments(self, problem: Problem, stack: TaskStack, traces: bool) -> Segments:
        return dls_segments(problem, stack, self.params)

    def _layout(self, solver: CompiledSolver) -> tuple:
        """(buffers, which rows they weight, LEVEL_ROWS or None when that is every row in
        order, SQRT_SPRING, PARAMS, :func:`damping_scale` by delta) of the solver's buffers,
        read once per build."""
        buffers = solver.buffers
        if solver.layout is None or solver.layout[0] is not buffers:
            rows = buffers.view(LEVEL_ROWS)
            weighted = np.zeros(solver.stack.n_rows, dtype=bool)
            weighted[rows] = True
            in_order = np.array_equal(rows, np.arange(solver.stack.n_rows))
            scales: dict[float, tuple[float, float]] = {}
            views = (buffers.view(SQRT_SPRING), buffers.view(PARAMS), scales)
            solver.layout = (buffers, weighted.tolist(), None if in_order else rows, *views)
        return solver.layout

    def layout_fits(self, solver: CompiledSolver) -> bool:
        """The weighted rows of each level are those with a positive spring: the layout
        (LEVEL_PTR, LEVEL_ROWS) holds while the query's zero springs are the prepared ones
        (springs are >= 0, so with every row weighted a count of nonzero ones suffices)."""
        spring, (_, weighted, rows, _, _, _) = solver.stack.spring, self._layout(solver)
        if rows is None:
            return np.count_nonzero(spring) == spring.size
        return (spring > 0.0).tolist() == weighted

    def write_query(self, solver: CompiledSolver, damping: float) -> dict:
        """lambda_max^2 and eps of the query's delta, and sqrt(K) of the weighted rows."""
        _, _, rows, sqrt_spring, params, scales = self._layout(solver)
        if damping not in scales:
            if len(scales) >= 64:  # a few deltas are usual; keep the cache small
                scales.clear()
            scales[damping] = damping_scale(self.params, damping)
        lambda_max_sq, eps = scales[damping]
        params[0], params[1] = lambda_max_sq, eps
        spring = solver.stack.spring
        np.sqrt(spring if rows is None else spring[rows], out=sqrt_spring)
        return {"damping": lambda_max_sq}
