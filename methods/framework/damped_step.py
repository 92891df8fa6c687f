"""The damped spring step of Table 1 (Eq. 26-27), shared by the spring-type methods."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg.lapack import dposv

from ikbench.methods.framework.protocol import Parameter
from ikbench.problems import Problem, TaskStack
from ikbench.problems.exceptions import IkBenchError

DELTA_PARAMETER = Parameter(
    "problem",
    "damping delta of Eq. 26, energy unit; 'problem' = the problem's Eq. 38 value",
    minimum=0.0,
    exclusive_minimum=True,
)


class DampingNotPositiveDefiniteError(IkBenchError, ArithmeticError):
    """The Cholesky factorization of D_k failed (D_k not positive definite)."""


def resolve_delta(value: Any, problem: Problem) -> float:
    """The damping constant delta: ``"problem"`` means the problem's Eq. 38 value."""
    return float(problem.damping if value in (None, "problem") else value)


class DampedSpringStep:
    """One step of Eq. 26-27 for given row springs, with preallocated work arrays.

    ``delta_q = D^{-1} J^T K e`` with ``D = J^T K J + (V / 2 + delta) I``, where K is the
    diagonal ``spring`` and V the energy the caller passes (Eq. 20 with that K), solved with
    a Cholesky factorization (LAPACK ``dposv``).

    Args:
        stack: The problem's task stack (sets the sizes).
        delta: The damping constant delta, energy unit.
    """

    def __init__(self, stack: TaskStack, delta: float) -> None:
        n_rows, n_joints = stack.J.shape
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
