"""Section 6.2's joint-limit rule: clamp at the limit, zero the column on the next step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _factories import LIMIT_RAD, limited_paper9, two_level_problem

from ikbench.methods import Multiplier, Spring, SpringZeta, iterate
from ikbench.problems import Problem, TaskStack, evaluate


def limited_problem(seed: int) -> Problem:
    base = two_level_problem(seed, q0_scale=0.0)  # targets from configurations up to 1.2 rad
    return dataclasses.replace(base, robot=limited_paper9(), id=f"test/limited/{seed}")


def test_limits_are_read_from_the_model() -> None:
    robot = limited_paper9()
    assert robot.has_limits
    np.testing.assert_array_equal(robot.lower_limits, -LIMIT_RAD)
    np.testing.assert_array_equal(robot.upper_limits, LIMIT_RAD)


def test_clamped_joint_gets_a_zero_column_on_the_next_step() -> None:
    problem = limited_problem(1)
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def step(q: np.ndarray, stack: TaskStack, energy: np.ndarray, k: int) -> np.ndarray:
        dq = 2.0 * stack.J.T @ (stack.spring * stack.e) / (np.linalg.norm(stack.J) ** 2 + 1.0)
        seen.append((stack.J.copy(), dq.copy()))
        return dq

    result = iterate(dataclasses.replace(problem, max_iter=60), step)
    assert np.all(np.abs(result.q) <= LIMIT_RAD + 1e-15)
    # Replay the iterates: wherever q_{k+1} hit a limit, column j of step k+1's J is zero.
    q = np.array(problem.q0)
    hits = 0
    for k in range(len(seen) - 1):
        q_next = q + seen[k][1]
        over = np.abs(q_next) > LIMIT_RAD
        if over.any():
            hits += 1
            assert np.all(seen[k + 1][0][:, over] == 0.0)
            assert np.all(seen[k + 1][1][over] == 0.0)
        q = np.clip(q_next, -LIMIT_RAD, LIMIT_RAD)
    assert hits > 0  # the problem does drive joints into their limits


@pytest.mark.parametrize("method", [Spring, SpringZeta, Multiplier])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_methods_stay_within_limits(method: type, seed: int) -> None:
    problem = limited_problem(seed)
    result = method().solve(problem)
    assert evaluate(problem, result.q).limit_violation == 0.0
    assert np.all(np.isfinite(result.level_energy_trace))
