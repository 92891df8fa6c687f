"""``spring``: the non-prioritized virtual-spring method (Section 3-4, Table 1).

Implements Eq. 15-16 with the damping of Eq. 26:
``q_{k+1} = q_k + D_k^{-1} J_k^T K e_k``, ``D_k = J_k^T K J_k + (V_k / 2 + delta) I_n``,
``V_k = 1/2 e_k^T K e_k`` (Eq. 20), solved with a Cholesky factorization (LAPACK ``dposv``).
All targets get their springs unscaled, whatever their level: this method ignores
priorities and minimizes the total energy (QP1).
"""

from __future__ import annotations

import numpy as np

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.damped_step import (
    DELTA_PARAMETER,
    DampedSpringStep,
    resolve_delta,
)
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.protocol import Method
from ikbench.problems import Problem, Result, TaskStack


class Spring(Method):
    """Non-prioritized virtual springs with joint damping (Table 1, Eq. 15, 20, 26, 27)."""

    name = "spring"
    description = "virtual springs, Levenberg-Marquardt joint damping, no priorities (Table 1)"
    capabilities = Capabilities(priorities="none")
    parameters = {
        "delta": DELTA_PARAMETER,
    }

    def solve(self, problem: Problem) -> Result:
        stack = TaskStack(problem)
        delta = resolve_delta(self.params["delta"], problem)
        damped_step = DampedSpringStep(stack, delta)
        spring_column = stack.spring[:, None]

        def step(q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            return damped_step(stack.J, spring_column, stack.e, sum(level_energy.tolist()))

        return iterate(problem, step, stack=stack, info={"delta": delta})
