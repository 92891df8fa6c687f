"""The damped spring step of Table 1 (Eq. 26-27), shared by the spring-type methods.

``delta_q = D^{-1} J^T K e`` with ``D = J^T K J + (V / 2 + delta) I``, where K is the diagonal
of the springs the method uses and V the energy it passes (Eq. 20 with that K), solved by
a Cholesky factorization. Compiled: explicit loops over the lower triangle of D, an in-place
Cholesky and two triangular solves, no allocation (for matrices of 6-18 rows and columns a
BLAS or LAPACK call costs more than the arithmetic).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ikbench.methods.framework.driver import DQ, N_LOOP_SLOTS, DampingNotPositiveDefiniteError
from ikbench.methods.framework.interface import Parameter
from ikbench.problems import Problem
from ikbench.problems.compiled import Packed, fseg, inline, iseg, jit
from ikbench.problems.kinematics import DIMS, J

__all__ = (
    "DELTA_PARAMETER",
    "DampingNotPositiveDefiniteError",
    "cholesky_solve",
    "damped_segments",
    "damped_spring_step",
    "delta_value",
    "packed_damped_step",
    "resolve_delta",
    "write_delta",
)

DELTA_PARAMETER = Parameter(
    "problem",
    "damping delta of Eq. 26, energy unit; 'problem' = the problem's Eq. 38 value",
    minimum=0.0,
    exclusive_minimum=True,
)


def resolve_delta(value: Any, problem: Problem) -> float:
    """The damping constant delta: ``"problem"`` means the problem's Eq. 38 value."""
    return delta_value(value, problem.damping)


def delta_value(value: Any, damping: float) -> float:
    """The damping constant delta (energy unit) of the parameter ``value``: ``"problem"`` (or
    None) means ``damping``, the problem's Eq. 38 value."""
    return float(damping if value is None or value == "problem" else value)


def write_delta(buffers: Packed, value: Any, damping: float) -> float:
    """Write delta (:func:`delta_value`) into the buffers' DELTA segment; returns it."""
    delta = delta_value(value, damping)
    buffers.floats[buffers.ints[2 * DELTA]] = delta
    return delta


@jit
def cholesky_solve(D, n, x):
    """Solve ``D x = b`` in place for a symmetric positive definite n x n D (row-major, n*n
    values; only its lower triangle is read, and overwritten by the Cholesky factor L) and
    b given in ``x``. Returns False, leaving x unsolved, if D is not positive definite."""
    for j in range(n):
        s = D[j * n + j]
        for k in range(j):
            s -= D[j * n + k] * D[j * n + k]
        if not s > 0.0:
            return False
        pivot = np.sqrt(s)
        D[j * n + j] = pivot
        for i in range(j + 1, n):
            s = D[i * n + j]
            for k in range(j):
                s -= D[i * n + k] * D[j * n + k]
            D[i * n + j] = s / pivot
    for i in range(n):  # L y = b
        s = x[i]
        for k in range(i):
            s -= D[i * n + k] * x[k]
        x[i] = s / D[i * n + i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        s = x[i]
        for k in range(i + 1, n):
            s -= D[k * n + i] * x[k]
        x[i] = s / D[i * n + i]
    return True


@inline
def damped_spring_step(jacobian, spring, e, energy, delta, D, delta_q):
    """Eq. 26-27: ``delta_q = (J^T K J + (V/2 + delta) I)^{-1} J^T K e`` into ``delta_q``.

    Args:
        jacobian: J, m x n (rows: target errors, columns: joints).
        spring: Diagonal of K, m values (energy per squared length unit or per rad^2).
        e: Error, m values (length unit, rad).
        energy: V of Eq. 20 with those springs, energy unit.
        delta: The damping constant delta of Eq. 26, energy unit.
        D: Work space of n*n values.
        delta_q: Output, n values (rad or length unit).

    Returns:
        False if D is not positive definite.
    """
    m, n = jacobian.shape
    damping = 0.5 * energy + delta
    for a in range(n):
        for b in range(a + 1):
            s = 0.0
            for r in range(m):
                s += jacobian[r, a] * (spring[r] * jacobian[r, b])
            D[a * n + b] = s
        D[a * n + a] += damping
        s = 0.0
        for r in range(m):
            s += e[r] * (spring[r] * jacobian[r, a])
        delta_q[a] = s  # tau = J^T K e (Eq. 10)
    return cholesky_solve(D, n, delta_q)


# Slots of the damped step in a method's packed buffers, after the driver's.
DELTA, D_WORK = N_LOOP_SLOTS, N_LOOP_SLOTS + 1
N_DAMPED_SLOTS = N_LOOP_SLOTS + 2


def damped_segments(nv: int, delta: float) -> list[tuple[int, np.ndarray]]:
    """The damped step's segments: delta (energy unit) and the n x n work space of D."""
    return [(DELTA, np.array([delta])), (D_WORK, np.zeros(nv * nv))]


@inline
def packed_damped_step(sf, si, mf, mi, spring, e, energy):
    """:func:`damped_spring_step` on the stack's J with the method's delta, dq into DQ."""
    dims = iseg(si, DIMS)
    jacobian = fseg(sf, si, J).reshape((dims[0], dims[1]))
    delta = fseg(mf, mi, DELTA)[0]
    return damped_spring_step(
        jacobian, spring, e, energy, delta, fseg(mf, mi, D_WORK), fseg(mf, mi, DQ)
    )
