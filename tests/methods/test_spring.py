"""The non-prioritized spring method (Table 1, Eq. 26-27) and the energy decrease of Eq. 25."""

from __future__ import annotations

import numpy as np
import pytest
from _factories import two_level_problem

from ikbench.methods import Spring
from ikbench.methods.numerics.damped_step import damped_spring_step
from ikbench.problems import TaskStack


@pytest.mark.parametrize("seed", range(8))
def test_energy_decrease_of_eq25_holds_on_spring_steps(seed: int) -> None:
    """Along the spring method's own iterates on random problems, every step has
    (i) D - 1/2 J^T K J positive definite (sufficient condition (1) of Section 4),
    (ii) the linearized energy decrease of Eq. 24-25 exactly, and (iii) an actual decrease
    of V (Eq. 20) that matches the prediction to first order once steps are small."""
    problem = two_level_problem(seed, q0_scale=0.4)
    stack = TaskStack(problem)
    work = np.empty(problem.robot.nv**2)
    K = stack.spring
    q = np.array(problem.q0)
    stack.update(q)
    energy = float(stack.level_energy().sum())
    for _ in range(40):
        e, J = stack.e.copy(), stack.J.copy()
        D = J.T @ (K[:, None] * J) + (0.5 * energy + problem.damping) * np.eye(problem.robot.nq)
        assert np.linalg.eigvalsh(D - 0.5 * J.T @ (K[:, None] * J)).min() > 0  # condition (1)
        dq = np.empty(problem.robot.nv)
        assert damped_spring_step(J, K, e, energy, problem.damping, work, dq)  # compiled
        np.testing.assert_allclose(D @ dq, J.T @ (K * e), rtol=1e-9, atol=1e-9)  # Eq. 15
        predicted = energy - dq @ (D - 0.5 * J.T @ (K[:, None] * J)) @ dq  # Eq. 25
        linearized = 0.5 * (e - J @ dq) @ (K * (e - J @ dq))  # Eq. 24, second line
        assert linearized == pytest.approx(predicted, rel=1e-9, abs=1e-9)
        assert predicted < energy
        q = q + dq
        stack.update(q)
        new_energy = float(stack.level_energy().sum())
        assert new_energy < energy  # the spring method decreases V on these problems
        if np.linalg.norm(dq) < 1e-3:
            assert new_energy - energy == pytest.approx(predicted - energy, rel=0.05, abs=1e-6)
        energy = new_energy


def test_spring_minimizes_total_energy_when_targets_agree() -> None:
    problem = two_level_problem(11, q0_scale=0.3)
    result = Spring().solve(problem)
    assert result.status == "converged"
    trace = result.energy_trace
    assert np.all(np.diff(trace) < 0)  # monotone decrease (QP1)


def test_spring_ignores_priorities_on_conflicting_targets() -> None:
    """Without zeta the high-priority target is pulled off by the low one (why Sec. 5 exists)."""
    problem = two_level_problem(5, conflict=True, q0_scale=0.3, max_iter=300)
    result = Spring().solve(problem)
    assert result.level_energy_trace[-1, 0] > problem.stopping.energy_tol
