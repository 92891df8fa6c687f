"""The shared iteration driver: one Pinocchio pass per iterate, the common stopping rule,
the update on the configuration manifold, and the joint-limit policy of Section 6.2."""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ikbench.problems import Problem, Result, Robot, Status, TaskStack

TWO_PI = 2.0 * math.pi


class LimitPolicy:
    """Section 6.2 on the robot's bounded joints, after every update: a joint that passes its
    limit is set to the limit and its Jacobian column is zeroed on the next step; a joint
    whose policy is ``wrap`` (a range of at least 2 pi) wraps modulo 2 pi into its range
    instead, and keeps its column.

    On a vector space with only clamped joints this works on whole vectors (q and step
    indices coincide), as fast as a plain ``np.clip``.
    """

    def __init__(self, robot: Robot) -> None:
        b = robot.bounds
        self.whole = robot.is_vector_space and not b.wrap.any()
        if self.whole:
            self.lower, self.upper = robot.lower_limits, robot.upper_limits
            self.clamped = np.zeros(robot.nq, dtype=bool)
            return
        self.q_index, self.v_index, self.wrap = b.q_index, b.v_index, b.wrap
        self.lower, self.upper = b.lower, b.upper
        self.clamped = np.zeros(b.q_index.size, dtype=bool)

    def zero_clamped_columns(self, jacobian: np.ndarray) -> None:
        """Zero the columns of the joints clamped at the last update."""
        if self.clamped.any():
            jacobian[:, self.clamped if self.whole else self.v_index[self.clamped]] = 0.0

    def apply(self, q: np.ndarray) -> None:
        """Bring q back within the limits, in place."""
        if self.whole:
            np.logical_or(q < self.lower, q > self.upper, out=self.clamped)
            np.clip(q, self.lower, self.upper, out=q)
            return
        values = q[self.q_index]
        outside = (values < self.lower) | (values > self.upper)
        wrapping = outside & self.wrap
        values[wrapping] = self.lower[wrapping] + np.mod(
            values[wrapping] - self.lower[wrapping], TWO_PI
        )
        np.logical_and(outside, ~self.wrap, out=self.clamped)
        q[self.q_index] = np.clip(values, self.lower, self.upper)


class Step(Protocol):
    """One configuration update of an iterative method.

    Called with the current iterate q_k (rad; not to be modified), the stack holding e(q_k)
    and J(q_k) (the Jacobian columns of clamped joints zeroed), the unscaled energy of each
    level at q_k (Eq. 20) and k; returns delta q, so that ``q_{k+1} = q_k + delta q``.
    """

    def __call__(
        self, q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray: ...


def iterate(
    problem: Problem,
    step: Step,
    *,
    stack: TaskStack | None = None,
    clamp_to_limits: bool = True,
    info: dict[str, Any] | None = None,
) -> Result:
    """Run the common iteration loop under the problem's stopping rule.

    At each k: one Pinocchio pass at q_k, unscaled level energies into the trace, then stop
    if the rule holds (``converged``), if k reached the cap (``max_iter``) or if the energy is
    not finite (``diverged``); otherwise ``q_{k+1} = q_k + step(q_k, stack, level_energy, k)``.

    The update is ``q + dq`` on a vector space and ``pin.integrate(model, q, dq)`` otherwise
    (continuous joints, a free flyer). Joint limits, when ``clamp_to_limits`` and the robot
    has them: :class:`LimitPolicy` (clamp and zero the column, or wrap).

    Returns:
        A :class:`Result` whose ``iterations`` is the number of updates applied.
    """
    stack = stack or TaskStack(problem)
    robot = problem.robot
    max_iter = problem.max_iter
    q = np.array(problem.q0, dtype=float)
    trace = np.empty((max_iter + 1, problem.n_levels))
    limits = LimitPolicy(robot) if clamp_to_limits and robot.has_limits else None
    model, vector_space = robot.model, robot.is_vector_space
    status = Status.MAX_ITER
    k = 0
    # A non-finite q after an update shows up as a non-finite energy at the next evaluation,
    # which every update is followed by, so q itself is not checked.
    for k in range(max_iter + 1):
        stack.update(q)
        energy = stack.level_energy()
        trace[k] = energy
        if not math.isfinite(sum(energy.tolist())):
            status = Status.DIVERGED
            break
        if stack.stopping_met(energy):
            status = Status.CONVERGED
            break
        if k == max_iter:
            break
        if limits is not None:
            limits.zero_clamped_columns(stack.J)
        if vector_space:
            q += step(q, stack, energy, k)
        else:
            q = pin.integrate(model, q, step(q, stack, energy, k))
        if limits is not None:
            limits.apply(q)
    return Result(
        q=q,
        status=status,
        iterations=k,
        level_energy_trace=trace[: k + 1].copy(),
        info=info if info is not None else {},
    )
