"""The shared iteration driver: one Pinocchio pass per iterate, the common stopping rule,
the joint-limit clamp of Section 6.2."""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ikbench.problems import Problem, Result, Status, TaskStack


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

    Joint limits (Section 6.2), when ``clamp_to_limits`` and the robot has them: a joint
    that passes its limit is set to the limit, and its Jacobian column is zeroed on the next
    step, so that step does not move it.

    Returns:
        A :class:`Result` whose ``iterations`` is the number of updates applied.
    """
    stack = stack or TaskStack(problem)
    robot = problem.robot
    max_iter = problem.max_iter
    q = np.array(problem.q0, dtype=float)
    trace = np.empty((max_iter + 1, problem.n_levels))
    use_limits = clamp_to_limits and robot.has_limits
    lower, upper = robot.lower_limits, robot.upper_limits
    clamped = np.zeros(robot.nq, dtype=bool)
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
        if use_limits and clamped.any():
            stack.J[:, clamped] = 0.0
        q += step(q, stack, energy, k)
        if use_limits:
            np.logical_or(q < lower, q > upper, out=clamped)
            np.clip(q, lower, upper, out=q)
    return Result(
        q=q,
        status=status,
        iterations=k,
        level_energy_trace=trace[: k + 1].copy(),
        info=info if info is not None else {},
    )
