"""``multiplier``: Sugihara's Hestenes-Powell multiplier method (Section 5.1, Eq. 31-32, 41).

Table 1's step (Eq. 26-27, unscaled K) with the error of the high-priority targets
replaced by ``e'_1 = e_1 + lambda_k`` (Eq. 31) and the multiplier updated by
``lambda_{k+1} = lambda_k + alpha e_1(q_k)``, ``lambda_0 = 0`` (Eq. 41; alpha = 1 is Eq. 32).
V_k in D_k is the energy of e'. The stopping rule uses the true e_1.

Orientation part of lambda: angle-axis vectors are not added. Each full-pose target keeps
a rotation Lambda_k (Lambda_0 = I), and

* ``e'_rot = log3(Lambda_k  R_d R(q_k)^T)`` -- Lambda shifts the desired rotation in the
  world frame, ``R_d' = Lambda_k R_d``, just as lambda_pos shifts the desired position;
* ``Lambda_{k+1} = exp3(alpha e_rot(q_k)) Lambda_k`` -- the new increment is composed on the
  left (world frame), the order in which the error rotation ``R_d R^T`` itself acts.

To first order both reduce to the vector sums of Eq. 31-32. With three or more levels every
level except the lowest carries a multiplier (each pushed towards its own zero error); this
is our generalization, the paper has two levels.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.damped_step import (
    DELTA_PARAMETER,
    DampedSpringStep,
    resolve_delta,
)
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.protocol import Method, Parameter
from ikbench.problems import Problem, Result, TaskStack


class MultiplierStep:
    """The step of Eq. 26-27 on e' (Eq. 31), and the multipliers of Eq. 41.

    Attributes:
        constrained: (target index, first row, desired rotation or None) of every target
            that carries a multiplier.
        lambda_pos: Position part of each multiplier, length unit.
        lambda_rot: Orientation part of each multiplier, a rotation Lambda_k.
    """

    def __init__(self, problem: Problem, stack: TaskStack, alpha: float, delta: float) -> None:
        self.alpha = alpha
        self.damped_step = DampedSpringStep(stack, delta)
        lowest = problem.n_levels - 1
        self.constrained = [
            (i, stack.row_start[i], t.rotation)
            for i, t in enumerate(problem.targets)
            if t.level < lowest or problem.n_levels == 1
        ]
        self.lambda_pos = [np.zeros(3) for _ in self.constrained]
        self.lambda_rot = [np.eye(3) for _ in self.constrained]
        self.e_prime = np.empty(stack.n_rows)
        self.spring_column = stack.spring[:, None]

    def __call__(
        self, q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray:
        e, e_prime, spring = stack.e, self.e_prime, stack.spring
        e_prime[:] = e
        for j, (i, s, desired) in enumerate(self.constrained):
            e_prime[s : s + 3] += self.lambda_pos[j]
            if desired is not None:
                frame_rotation = stack.frame_rotations[i]
                e_prime[s + 3 : s + 6] = pin.log3(self.lambda_rot[j] @ desired @ frame_rotation.T)
        energy = 0.5 * float(np.dot(spring * e_prime, e_prime))
        delta_q = self.damped_step(stack.J, self.spring_column, e_prime, energy)
        for j, (_, s, desired) in enumerate(self.constrained):
            self.lambda_pos[j] += self.alpha * e[s : s + 3]
            if desired is not None:
                self.lambda_rot[j] = pin.exp3(self.alpha * e[s + 3 : s + 6]) @ self.lambda_rot[j]
        return delta_q


class Multiplier(Method):
    """Sugihara's multiplier method with the alpha of Eq. 41."""

    name = "multiplier"
    description = "Sugihara's multiplier method with gain alpha (Eq. 31-32, 41)"
    capabilities = Capabilities(priorities="strict")
    parameters = {
        "alpha": Parameter(
            0.4, "multiplier gain alpha of Eq. 41 (Eq. 32 is alpha = 1)", minimum=0.0
        ),
        "delta": DELTA_PARAMETER,
    }

    def solve(self, problem: Problem) -> Result:
        stack = TaskStack(problem)
        delta = resolve_delta(self.params["delta"], problem)
        step = MultiplierStep(problem, stack, float(self.params["alpha"]), delta)
        return iterate(problem, step, stack=stack, info={"delta": delta})
