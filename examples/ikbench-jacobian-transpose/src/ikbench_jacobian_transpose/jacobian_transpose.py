"""``jacobian_transpose``: gradient descent on the spring energy with an exact line step.

At q_k, with the stacked error e_k, Jacobian J_k and the per-row spring constants K (every
level below the top scaled by ``level_weight ** level``), the step is

    g_k = J_k^T K e_k,        dq_k = step_scale * (g_k^T g_k) / (g_k^T J_k^T K J_k g_k) g_k,

the steepest-descent direction of V = 1/2 e^T K e with the step length that minimises V
on the linearised model (Wolovich & Elliott 1984; step length as in Buss & Kim 2005).
With the default ``level_weight = 1e-4`` the lower levels barely pull, so the top level
converges; priority is only approximate, which is what a weighted method gives.

This module follows the ikbench method interface (plugin API 2.x) without the optional base
class: a class with ``name``, ``parameters`` (plain defaults) and a keyword-argument
constructor, and ``solve(problem) -> Result``, plus the optional ``info`` (its role and its
figure style; no default suite, so it runs where ``--method`` names it). It uses ikbench's
``iterate`` helper, so it stops under the problem's rule like every other method. It is
self-contained, so it also loads with ``ikbench run --plugin path/to/jacobian_transpose.py``.
"""

from __future__ import annotations

import numpy as np

import ikbench
from ikbench import FigureStyle, MethodInfo
from ikbench.methods import iterate
from ikbench.problems import Problem, Result, TaskStack

if ikbench.PLUGIN_API_VERSION.split(".")[0] != "2":  # written against the 2.x interface
    raise ImportError(f"needs the ikbench plugin API 2.x, found {ikbench.PLUGIN_API_VERSION}")


class JacobianTranspose:
    """Jacobian-transpose steps with the exact step length of the linearised energy."""

    name = "jacobian_transpose"
    info = MethodInfo(role="other", style=FigureStyle("#882255", "p", "-"))
    parameters = {
        "level_weight": 1e-4,  # spring scale of level l is level_weight ** l
        "step_scale": 1.0,  # fraction of the line-minimising step taken
    }

    def __init__(self, level_weight: float = 1e-4, step_scale: float = 1.0) -> None:
        if not level_weight >= 0.0 or not step_scale > 0.0:
            raise ValueError(
                f"jacobian_transpose: need level_weight >= 0 and step_scale > 0, got "
                f"{level_weight}, {step_scale}"
            )
        self.level_weight = float(level_weight)
        self.step_scale = float(step_scale)

    def solve(self, problem: Problem) -> Result:
        """Iterate from ``problem.q0`` under the problem's stopping rule."""
        stack = TaskStack(problem)
        spring = stack.spring * self.level_weight ** stack.row_level.astype(float)
        weighted_error = np.empty(stack.n_rows)
        direction = np.empty(problem.robot.nv)  # a step has nv entries (nq on the manifold)
        image = np.empty(stack.n_rows)

        def step(q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            np.multiply(spring, stack.e, out=weighted_error)
            np.dot(stack.J.T, weighted_error, out=direction)
            np.dot(stack.J, direction, out=image)
            curvature = float(np.dot(spring * image, image))
            if curvature <= 0.0:  # at a stationary point of the weighted energy
                return np.zeros_like(direction)
            return (self.step_scale * float(np.dot(direction, direction)) / curvature) * direction

        return iterate(problem, step, stack=stack)


IKBENCH_METHODS = [JacobianTranspose]
