"""Time per iteration of every method against the floor: Pinocchio FK + frame Jacobians.

The problems are the paper's singular test on ``paper9`` and an unreachable Panda problem:
their targets are out of reach, so the methods run the full iteration cap and set-up is
amortised. The floor is measured in the same process, for the same robot and the final q of
the solve (:func:`ikbench.bench.run.floor.floor_time_per_iteration`). The goals are the
methods' declared ``MethodInfo.speed_goal`` (spring_zeta 3x, spring and multiplier 4x,
dls_nullspace 5x); the ratio is reported, and fails the test only with
``--ikbench-speed-goal-fail``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ikbench.bench.measure.benchmarks import solve_extra_info, speed_goals, timed_solve
from ikbench.bench.measure.speed import SpeedFigure, speed_problems
from ikbench.bench.run.floor import floor_time_per_iteration
from ikbench.problems import Problem, Status, TaskStack

# Every method on every suite's sample: the slow tier, even as a smoke test.
pytestmark = pytest.mark.slow

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


SPEED_PROBLEMS = {p.id: p for p in speed_problems()}


@pytest.fixture(scope="module", params=list(SPEED_PROBLEMS))
def speed_problem(request) -> Problem:
    """paper9's singular test and an unreachable Panda problem (both run their full cap)."""
    return SPEED_PROBLEMS[request.param]


def test_time_per_iteration(
    benchmark, ikbench_variant, ikbench_timing, speed_problem, speed_figures, speed_goal_fail
) -> None:
    benchmark.group = f"per-iteration solve: {speed_problem.id}"
    solve = timed_solve(
        benchmark,
        speed_problem,
        ikbench_variant,
        "paper",
        rounds=3 if ikbench_timing else 1,
        warmup_rounds=1 if ikbench_timing else 0,
    )
    if solve.row["status"] == Status.NOT_APPLICABLE:  # e.g. a single-pose peer, two frames
        pytest.skip(solve.row["message"])
    assert solve.row["status"] != Status.ERROR, solve.row["message"]
    evaluated = solve.row["iterations"] + 1  # q_0 ... q_iterations, one Pinocchio pass each
    solve_time = benchmark.stats.stats.min if ikbench_timing else solve.row["wall_time_s"]
    q = solve.result.q if np.isfinite(solve.result.q).all() else speed_problem.q0
    floor = floor_time_per_iteration(speed_problem, q, repeat=2000 if ikbench_timing else 20)
    figure = SpeedFigure(
        ikbench_variant.label,
        speed_problem.id,
        solve.row["iterations"],
        solve_time / evaluated,
        floor,
    )
    goal = speed_goals().get(ikbench_variant.name)
    benchmark.extra_info.update(solve_extra_info(solve, kind="per_iteration"))
    benchmark.extra_info.update(
        time_per_iter_s=figure.time_per_iter_s,
        floor_per_iter_s=floor,
        ratio_to_floor=figure.ratio,
        goal_ratio=goal,
    )
    if ikbench_timing:
        speed_figures.append(figure)
    assert figure.time_per_iter_s > 0 and floor > 0
    if speed_goal_fail and goal is not None:
        assert figure.ratio <= goal, f"{figure.ratio:.2f}x the floor, goal <= {goal}x"


def test_floor_pass(benchmark, speed_problem) -> None:
    """The floor itself: one FK + joint Jacobians + each target's frame Jacobian.

    Fixed rounds x iterations (not calibrated) keep a saved JSON small: 1000 timings.
    """
    benchmark.group = f"per-iteration floor: {speed_problem.robot.name}"
    model = speed_problem.robot.model
    data = model.createData()
    frame_ids = [speed_problem.robot.frame_id(t.frame) for t in speed_problem.targets]
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, model.nq)

    def floor_pass() -> list[np.ndarray]:
        pin.computeJointJacobians(model, data, q)
        jacobians = []
        for fid in frame_ids:
            pin.updateFramePlacement(model, data, fid)
            jacobians.append(pin.getFrameJacobian(model, data, fid, LWA))
        return jacobians

    jacobians = benchmark.pedantic(floor_pass, rounds=1000, iterations=20, warmup_rounds=10)
    stack = TaskStack(speed_problem)  # the floor computes what every method needs
    stack.update(q)
    for start, target, jacobian in zip(
        stack.row_start, speed_problem.targets, jacobians, strict=True
    ):
        np.testing.assert_allclose(
            stack.J[start : start + target.n_rows], jacobian[: target.n_rows]
        )
