"""``dls_nullspace``: damped-least-squares task priority by null-space projection.

Velocity-level task-priority IK, iterated to a position solution ``q <- q + gamma dq``
under the common stopping rule (:func:`ikbench.methods.iterate`). Every level l works on its
spring-weighted rows ``A_l = W_l J_l``, ``b_l = W_l e_l`` with ``W_l = diag(sqrt(K))``
(:mod:`ikbench.methods.framework.weighted_levels`), so each level's least-squares problem
is its spring energy V_l (Eq. 20).

Damped pseudo-inverse (Nakamura & Hanafusa 1986; Wampler 1986):
``X^# y = X^T (X X^T + lambda^2 I)^{-1} y``, computed with a Cholesky factorization
(``scipy.linalg.cho_factor``/``cho_solve``), never an explicit inverse; when ``lambda = 0``
and ``X X^T`` is singular the minimum-norm least-squares solution (``scipy.linalg.lstsq``,
SVD) is used instead.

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
projectors); ``(A_l P_{l-1})^+ (A_l P_{l-1}) = V_r V_r^T`` from an SVD, with singular
values below ``RANK_RCOND`` times the largest treated as zero. Only the task inverses
are damped.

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
from scipy.linalg import LinAlgError, cho_factor, cho_solve, lstsq, svd

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.protocol import Method, Parameter
from ikbench.methods.framework.weighted_levels import WeightedLevels, cap_step
from ikbench.problems import Problem, Result, TaskStack

NUMERIC_PARAMETERS = ("damping_factor", "threshold", "gain", "max_step")
RANK_RCOND = 1e-10  # relative singular-value cut-off of the null-space projectors


def damped_solve(X: np.ndarray, y: np.ndarray, lambda_sq: float) -> np.ndarray:
    """``X^T (X X^T + lambda^2 I)^{-1} y`` by Cholesky; min-norm least squares if singular."""
    gram = X @ X.T
    gram.flat[:: gram.shape[0] + 1] += lambda_sq
    try:
        return X.T @ cho_solve(cho_factor(gram, check_finite=False), y, check_finite=False)
    except LinAlgError:
        return lstsq(X, y, check_finite=False)[0]


def singular_values(X: np.ndarray) -> np.ndarray:
    """All m singular values of an m x n matrix (zeros appended when m > n)."""
    s = svd(X, compute_uv=False, check_finite=False)
    return np.concatenate([s, np.zeros(max(0, X.shape[0] - s.size))])


def damping_sq(X: np.ndarray, rule: str, lambda_max_sq: float, eps: float) -> float:
    """lambda^2 for the matrix X under ``rule`` (see the module docstring)."""
    if rule in ("fixed", "energy"):
        return lambda_max_sq
    s = singular_values(X)
    if rule == "sigma_min":
        sigma_min = float(s.min(initial=np.inf))
        return (1.0 - (sigma_min / eps) ** 2) * lambda_max_sq if sigma_min < eps else 0.0
    # manipulability: compare w / w_0 = prod(s_i / eps) without overflow
    ratio = float(np.prod(s / eps))
    return lambda_max_sq * (1.0 - ratio) ** 4 if ratio < 1.0 else 0.0


def project_out(P: np.ndarray, X: np.ndarray) -> None:
    """``P <- P - X^+ X`` in place, X = A P (exact orthogonal projector update)."""
    if X.shape[0] == 0:
        return
    _, s, vt = svd(X, full_matrices=False, check_finite=False)
    if s.size == 0 or s[0] == 0.0:
        return
    v = vt[s > RANK_RCOND * s[0]]
    P -= v.T @ v


class DlsNullspace(Method):
    """Damped least squares with null-space task priority (Siciliano-Slotine / Chiaverini)."""

    name = "dls_nullspace"
    description = "damped least squares, null-space priority (Siciliano-Slotine 1991)"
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

    def solve(self, problem: Problem) -> Result:
        values = {k: float(self.params[k]) for k in NUMERIC_PARAMETERS}
        rule, chiaverini = self.params["damping_rule"], self.params["variant"] == "chiaverini"
        energy_rule = rule == "energy"
        lambda_max_sq = values["damping_factor"] * problem.damping
        eps = values["threshold"] * np.sqrt(lambda_max_sq)
        gain, max_step = values["gain"], values["max_step"]
        stack = TaskStack(problem)
        levels = WeightedLevels(stack)
        n = problem.robot.nv
        projector = np.empty((n, n))
        delta_q = np.empty(n)
        last_level = problem.n_levels - 1

        def step(q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            levels.update(stack)
            projector[:] = np.eye(n)
            delta_q[:] = 0.0
            for level, (A, b) in enumerate(zip(levels.A, levels.b, strict=True)):
                if A.shape[0] == 0:
                    continue
                projected = A @ projector
                energy_term = 0.5 * level_energy[level] if energy_rule else 0.0
                if chiaverini:
                    lambda_sq = damping_sq(A, rule, lambda_max_sq, eps) + energy_term
                    delta_q[:] += projector @ damped_solve(A, b, lambda_sq)
                else:
                    lambda_sq = damping_sq(projected, rule, lambda_max_sq, eps) + energy_term
                    delta_q[:] += damped_solve(projected, b - A @ delta_q, lambda_sq)
                if level < last_level:
                    project_out(projector, projected)
            return cap_step(gain * delta_q, max_step)

        return iterate(problem, step, stack=stack, info={"damping": lambda_max_sq})
