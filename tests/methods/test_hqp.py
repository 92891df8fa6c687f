"""``hqp`` stays feasible: limits box never empty, solver failures fall back to z = 0."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _factories import LIMIT_RAD, fk, limited_paper9

import ikbench.methods.hqp as hqp_module
from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods.framework.registry import parse_method_spec
from ikbench.problems import (
    Problem,
    ProblemDefinitionError,
    Status,
    StoppingRule,
    Target,
    TaskStack,
    build_suite,
    evaluate,
    spring_rules,
)

UNREACHABLE_G1_ID = "unreachable/g1/021"  # DAQP reports a feasible level-1 QP infeasible


def conflicting_limited_problem(q0_rad: float) -> Problem:
    """paper9 with limits +-0.6 rad (mm). Level 0: the pose of ``ee`` at a configuration
    within +-0.4 rad (reachable within the limits); level 1: the position of
    ``link6_centre`` at 1.2 rad on every joint, which conflicts with level 0 and lies past
    the limits. q0 is ``q0_rad`` on every joint."""
    robot = limited_paper9()
    q_top = np.random.default_rng(3).uniform(-0.4, 0.4, robot.nq)
    ee = fk("paper9", q_top, "ee")
    link = fk("paper9", np.full(robot.nq, 1.2), "link6_centre")
    rules = spring_rules(robot.reach)
    return Problem(
        id="test/hqp/conflict-limited",
        robot=robot,
        targets=(
            Target("ee", ee.translation, ee.rotation, kf=rules.kf, km=rules.km, level=0),
            Target("link6_centre", link.translation, None, kf=1.0, km=0.0, level=1),
        ),
        q0=np.full(robot.nq, q0_rad),
        stopping=StoppingRule(energy_tol=0.1, levels=(0,)),
        max_iter=200,
        damping=rules.delta,
        family="test",
    )


def test_unreachable_g1_problem_ends_without_error() -> None:
    (problem,) = [
        p for p in build_suite("unreachable", 25, None, ["g1"]) if p.id == UNREACHABLE_G1_ID
    ]
    solve = solve_job(Job(problem, parse_method_spec("hqp")))
    assert solve.row["status"] != Status.ERROR, solve.row["message"]
    assert np.all(np.isfinite(solve.result.q))
    assert solve.result.info["qp_fallbacks"] <= solve.result.info["qp_solves"]


def test_a_configuration_beyond_limits_by_more_than_max_step_has_a_feasible_step() -> None:
    """The limits box clipped into the max_step box is never empty: at q = 0.9 rad (0.3 rad
    past the limit, max_step 0.1 rad) the step bounds are -0.1 rad per joint. (A problem
    cannot start there: its q0 must be within the limits.)"""
    problem = conflicting_limited_problem(0.5)
    with pytest.raises(ProblemDefinitionError, match=r"q0: entry 0 .* outside its limits"):
        conflicting_limited_problem(0.9)
    solve = solve_job(Job(problem, parse_method_spec("hqp:max_step=0.1")))
    assert solve.row["status"] != Status.ERROR, solve.row["message"]
    assert solve.result.info["qp_fallbacks"] == 0
    assert evaluate(problem, solve.result.q).limit_violation == 0.0
    step = hqp_module.HqpStep(problem, TaskStack(problem), _params(max_step=0.1))
    lo, up = step.bounds(np.full(problem.robot.nq, 0.9))
    np.testing.assert_array_equal(lo, -0.1)
    np.testing.assert_array_equal(up, -0.1)


def _params(**overrides: object) -> dict:
    return {**parse_method_spec("hqp").params, **overrides}


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_failed_lower_level_keeps_the_higher_levels_step(
    solver: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With every level-1 QP failing, the iterates are those of level 0 alone."""
    problem = conflicting_limited_problem(0.0)
    top_only = dataclasses.replace(problem, targets=problem.targets[:1])
    spec = parse_method_spec(f"hqp:solver={solver}")
    alone = spec.create().solve(top_only)
    solve_qp = hqp_module.qpsolvers.solve_qp
    nv = problem.robot.nv

    def fail_below_top(P: np.ndarray, *args: object, **kwargs: object) -> np.ndarray | None:
        return solve_qp(P, *args, **kwargs) if P.shape[0] == nv else None

    monkeypatch.setattr(hqp_module.qpsolvers, "solve_qp", fail_below_top)
    result = spec.create().solve(problem)
    assert result.status != Status.ERROR
    assert result.iterations == alone.iterations
    assert result.info["qp_fallbacks"] == result.iterations
    assert "level QPs not solved" in result.message
    np.testing.assert_array_equal(result.q, alone.q)
    np.testing.assert_array_equal(result.level_energy_trace[:, 0], alone.level_energy_trace[:, 0])


def test_conflicting_levels_at_the_limits_keep_the_top_level() -> None:
    """Level 1 conflicts with level 0 and with the limits: level 0 still converges, within
    the limits, and the lower level does not degrade it."""
    problem = conflicting_limited_problem(0.0)
    solve = solve_job(Job(problem, parse_method_spec("hqp")))
    assert solve.row["status"] == Status.CONVERGED, solve.row["message"]
    assert evaluate(problem, solve.result.q).limit_violation == 0.0
    assert np.any(np.abs(solve.result.q) == LIMIT_RAD)  # a limit binds
