"""``hqp``: strict lexicographic priority, one hierarchical QP per iteration.

Each iteration solves the linearized stack lexicographically (Kanoun, Lamiraux & Wieber
2011; Escande, Mansard & Wieber 2014) as a cascade of small QPs, one per level, each
solved by a maintained QP solver through ``qpsolvers`` (DAQP by default). With the
spring-weighted rows ``A_l = W_l J_l``, ``b_l = W_l e_l``
(:mod:`ikbench.methods.framework.weighted_levels`; ``1/2 ||b_l||^2`` is V_l of Eq. 20),
level l solves::

    min_z  1/2 ||A_l (x_{l-1} + Z_{l-1} z) - b_l||^2 + 1/2 lambda_l^2 ||z||^2
    s.t.   lower - q <= x_{l-1} + Z_{l-1} z <= upper - q      (joint limits, if any)
           |x_{l-1} + Z_{l-1} z|_inf <= max_step               (if max_step > 0)

then ``x_l = x_{l-1} + Z_{l-1} z*`` and ``Z_l = Z_{l-1} N``, N an orthonormal basis of the
null space of ``A_l Z_{l-1}`` (SVD, ``scipy.linalg.null_space``). Keeping the higher levels
on their achieved values ``A_j x = A_j x_j`` is done by this null-space parametrization
rather than by equality constraints, so rank-deficient levels (e.g. at the singular
straight-up start) never give the QP solver dependent constraints. ``x_0 = 0``,
``Z_{-1} = I``; the step is ``dq = gain * x_last``.

Damping (the regularization of each level's increment, Escande et al. 2014, Sec. 4.3):
``lambda_l^2 = damping_factor * delta`` (``damping_rule="fixed"``), or that plus
``V_l / 2`` of the level (``"energy"``, the default: the damping ``V/2 + delta`` of Eq. 26
applied per level, so with the defaults the top level's QP is Table 1's step for that level
alone). delta is the problem's damping constant (Eq. 38, energy unit), which scales with
L^2 K_f, so the dimensionless ``damping_factor`` suits robots in mm and in m. Measured on
the paper's tests (docs/baselines.md): ``fixed`` with factor 1 oscillates on tests 1, 3, 4;
``fixed`` with factor 100 and the default ``energy`` with factor 1 converge on all four.

Why not DAQP's own hierarchical mode (``daqp.solve(..., break_points=...)``): in DAQP 0.11
it solves the same lexicographic least-distance problem but with a fixed internal
regularization (``rho_soft`` is overridden, we measured no effect of the setting), so the
per-level damping this baseline needs cannot be set.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import qpsolvers
from scipy.linalg import null_space
from scipy.sparse import csc_matrix

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.protocol import Method, Parameter
from ikbench.methods.framework.weighted_levels import WeightedLevels, qp_distributions
from ikbench.problems import Problem, Result, TaskStack
from ikbench.problems.exceptions import IkBenchError

QP_SOLVERS = ("daqp", "proxqp", "quadprog", "osqp")
NULL_SPACE_RCOND = 1e-10  # relative singular-value cut-off of the null-space bases


class HqpSolverError(IkBenchError, ArithmeticError):
    """The QP solver found no solution for a level of the hierarchy."""


def _box_rows(
    Z: np.ndarray, x: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``G z <= h`` for ``lower <= x + Z z <= upper`` over the finite bounds."""
    up, lo = np.isfinite(upper), np.isfinite(lower)
    if not (up.any() or lo.any()):
        return None, None
    G = np.vstack([Z[up], -Z[lo]])
    h = np.concatenate([upper[up] - x[up], x[lo] - lower[lo]])
    return G, h


class HqpStep:
    """One lexicographic cascade of damped QPs per iteration (module docstring).

    Attributes:
        qp_solves: QPs solved so far.
    """

    def __init__(self, problem: Problem, stack: TaskStack, params: dict) -> None:
        self.solver = params["solver"]
        self.energy_rule = params["damping_rule"] == "energy"
        self.base_sq = float(params["damping_factor"]) * problem.damping
        self.gain, self.max_step = float(params["gain"]), float(params["max_step"])
        self.robot = problem.robot
        self.levels = WeightedLevels(stack)
        self.qp_solves = 0

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step bounds (rad): joint limits minus q, intersected with the max_step box."""
        lo, up = self.robot.step_bounds(q)
        if self.max_step > 0:
            lo, up = np.maximum(lo, -self.max_step), np.minimum(up, self.max_step)
        return lo, up

    def __call__(
        self, q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray:
        self.levels.update(stack)
        lo, up = self.bounds(q)
        n = self.robot.nv
        x, Z = np.zeros(n), np.eye(n)
        for level, (A, b) in enumerate(zip(self.levels.A, self.levels.b, strict=True)):
            if A.shape[0] == 0 or Z.shape[1] == 0:
                continue
            AZ = A @ Z
            lambda_sq = self.base_sq + (0.5 * level_energy[level] if self.energy_rule else 0.0)
            P = AZ.T @ AZ
            P.flat[:: P.shape[0] + 1] += lambda_sq
            c = AZ.T @ (A @ x - b)
            G, h = _box_rows(Z, x, lo, up)
            if self.solver == "osqp":  # OSQP takes sparse matrices only
                P, G = csc_matrix(P), None if G is None else csc_matrix(G)
            z = qpsolvers.solve_qp(P, c, G, h, solver=self.solver)
            self.qp_solves += 1
            if z is None:
                raise HqpSolverError(f"{self.solver} found no solution at level {level}, k={k}")
            # The solver meets the bounds only to its tolerance; clipping keeps z = 0
            # strictly feasible for the next level, so round-off cannot make it infeasible.
            x = np.clip(x + Z @ z, lo, up)
            Z = Z @ null_space(AZ, rcond=NULL_SPACE_RCOND)
        return self.gain * x


class Hqp(Method):
    """Strict hierarchical QP (lexicographic cascade, damped levels, joint limits)."""

    name = "hqp"
    description = "strict lexicographic hierarchical QP, one cascade per iteration"
    capabilities = Capabilities(priorities="strict", joint_limits="constraint")
    parameters = {
        "solver": Parameter("daqp", "QP solver used through qpsolvers", QP_SOLVERS),
        "damping_rule": Parameter(
            "energy", "lambda_l^2: fixed, or plus V_l/2 of the level (Eq. 26)", ("fixed", "energy")
        ),
        "damping_factor": Parameter(
            1.0,
            "fixed part of lambda_l^2 in units of delta (Eq. 38); dimensionless",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "gain": Parameter(
            1.0, "step gain of q <- q + gain dq", minimum=0.0, exclusive_minimum=True
        ),
        "max_step": Parameter(
            0.0, "bound on each joint step inside the QP, rad; 0 = none", minimum=0.0
        ),
    }

    @classmethod
    def distributions_for(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        """qpsolvers and the selected QP solver's distribution."""
        return qp_distributions(params["solver"])

    def solve(self, problem: Problem) -> Result:
        stack = TaskStack(problem)
        step = HqpStep(problem, stack, self.params)
        result = iterate(problem, step, stack=stack, info={"damping": step.base_sq})
        result.info["qp_solves"] = step.qp_solves
        return result
