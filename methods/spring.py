"""``spring``: the non-prioritized virtual-spring method (Section 3-4, Table 1).

Implements Eq. 15-16 with the damping of Eq. 26:
``q_{k+1} = q_k + D_k^{-1} J_k^T K e_k``, ``D_k = J_k^T K J_k + (V_k / 2 + delta) I_n``,
``V_k = 1/2 e_k^T K e_k`` (Eq. 20), solved with a Cholesky factorization (LAPACK ``dposv``).
All targets get their springs unscaled, whatever their level: this method ignores
priorities and minimizes the total energy (QP1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg.lapack import dposv

from methods.base import Method, Parameter, iterate
from problems import Problem, Result, TaskStack
from problems.exceptions import IkBenchError


class DampingNotPositiveDefiniteError(IkBenchError, ArithmeticError):
    """The Cholesky factorization of D_k failed (D_k not positive definite)."""


DELTA_PARAMETER = Parameter(
    "problem",
    "damping delta of Eq. 26, energy unit; 'problem' = the problem's Eq. 38 value",
    minimum=0.0,
    exclusive_minimum=True,
)


def resolve_delta(value: Any, problem: Problem) -> float:
    """The damping constant delta: ``"problem"`` means the problem's Eq. 38 value."""
    return float(problem.damping if value in (None, "problem") else value)


class DampedSpringStep:
    """One step of Eq. 26-27 for given row springs, with preallocated work arrays.

    ``delta_q = D^{-1} J^T K e`` with ``D = J^T K J + (V / 2 + delta) I``, where K is the
    diagonal ``spring`` and V the energy the caller passes (Eq. 20 with that K).
    """

    def __init__(self, n_rows: int, n_joints: int, delta: float) -> None:
        self.delta = delta
        self._kj = np.empty((n_rows, n_joints))
        self._d = np.empty((n_joints, n_joints))
        self._tau = np.empty(n_joints)
        self._diagonal = self._d.reshape(-1)[:: n_joints + 1]

    def __call__(
        self, J: np.ndarray, spring_column: np.ndarray, e: np.ndarray, energy: float
    ) -> np.ndarray:
        """Delta q for Jacobian J (m x n), springs as an (m, 1) column, error e, energy V."""
        kj = np.multiply(J, spring_column, out=self._kj)  # K J
        np.dot(J.T, kj, out=self._d)  # J^T K J
        self._diagonal += 0.5 * energy + self.delta
        np.dot(e, kj, out=self._tau)  # tau = J^T K e (Eq. 10)
        _, delta_q, info = dposv(self._d, self._tau, overwrite_a=1)
        if info != 0:
            raise DampingNotPositiveDefiniteError(f"Cholesky of D_k failed (LAPACK info={info})")
        return delta_q


class Spring(Method):
    """Non-prioritized virtual springs with joint damping (Table 1, Eq. 15, 20, 26, 27)."""

    name = "spring"
    description = "virtual springs, Levenberg-Marquardt joint damping, no priorities (Table 1)"
    parameters = {
        "delta": DELTA_PARAMETER,
    }

    def solve(self, problem: Problem) -> Result:
        stack = TaskStack(problem)
        delta = resolve_delta(self.params["delta"], problem)
        damped_step = DampedSpringStep(stack.n_rows, problem.robot.nq, delta)
        spring_column = stack.spring[:, None]

        def step(stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            return damped_step(stack.J, spring_column, stack.e, sum(level_energy.tolist()))

        return iterate(problem, step, stack=stack, info={"delta": delta})
