"""The baselines dls_nullspace, mink and hqp, judged by the common evaluator."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods.framework.interface import MethodParameterError
from ikbench.methods.framework.registry import parse_method_spec
from ikbench.problems import (
    Problem,
    Robot,
    StoppingRule,
    Target,
    build_paper9,
    evaluate,
    get_robot,
    paper_problems,
    spring_rules,
)

BASELINES = ("dls_nullspace", "mink", "hqp")
STRICT = ("dls_nullspace", "hqp", "spring_zeta")
TOL = 0.1


def reachable_problem(robot: Robot, seed: int, spread: float = 0.4) -> Problem:
    """Two levels built from the forward kinematics of a random q*: both reachable at once.

    Level 0: full pose of ``ee``; level 1: position of ``link6_centre``. q0 is q* plus a
    uniform perturbation of +-``spread`` rad; both levels must reach V < 0.1.
    """
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    q_star = rng.uniform(lower, upper)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q_star)
    ee = data.oMf[robot.frame_id("ee")]
    mid = data.oMf[robot.frame_id("link6_centre")]
    rules = spring_rules(robot.reach)
    targets = (
        Target("ee", ee.translation, ee.rotation, kf=rules.kf, km=rules.km, level=0),
        Target("link6_centre", mid.translation, None, kf=1.0, level=1),
    )
    q0 = np.clip(q_star + rng.uniform(-spread, spread, robot.nq), lower, upper)
    return Problem(
        id=f"test/reachable{seed}",
        robot=robot,
        targets=targets,
        q0=q0,
        stopping=StoppingRule(energy_tol=TOL, levels=(0, 1)),
        max_iter=300,
        damping=rules.delta,
    )


def conflicting_problem(max_iter: int = 150) -> Problem:
    """Paper Test 1, whose level-1 target is unreachable while level 0 holds, run until both
    levels are below 0.1 -- which cannot happen -- so every method runs to the cap."""
    test1 = paper_problems()[0]
    return Problem(
        id="test/conflict",
        robot=test1.robot,
        targets=test1.targets,
        q0=test1.q0,
        stopping=StoppingRule(energy_tol=TOL, levels=(0, 1)),
        max_iter=max_iter,
        damping=test1.damping,
    )


@pytest.mark.parametrize("method", BASELINES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_converges_on_reachable_two_level_problems(method: str, seed: int) -> None:
    problem = reachable_problem(get_robot("paper9"), seed)
    solve = solve_job(Job(problem, parse_method_spec(method)))
    assert solve.row["status"] == "converged", solve.row["message"]
    assert solve.row["verified"]
    assert solve.row["energy_l0"] < TOL and solve.row["energy_l1"] < TOL


@pytest.mark.parametrize(
    "spec",
    [
        "dls_nullspace:variant=chiaverini",
        "dls_nullspace:damping_rule=manipulability",
        "dls_nullspace:damping_rule=sigma_min",
        "dls_nullspace:max_step=0.2,gain=0.8",
        "hqp:solver=proxqp",
        "hqp:solver=quadprog",
        "hqp:damping_rule=fixed,damping_factor=100",
        "hqp:max_step=0.2",
        "mink:solver=proxqp",
        "mink:priority=constraint",
    ],
)
def test_variants_converge_on_a_reachable_problem(spec: str) -> None:
    problem = reachable_problem(get_robot("paper9"), 3, spread=0.2)
    solve = solve_job(Job(problem, parse_method_spec(spec)))
    assert solve.row["status"] == "converged", solve.row["message"]


@pytest.mark.parametrize("method", STRICT)
def test_strict_methods_keep_the_top_level_on_a_conflicting_problem(method: str) -> None:
    problem = conflicting_problem()
    solve = solve_job(Job(problem, parse_method_spec(method)))
    assert solve.row["status"] == "max_iter"  # level 1 cannot reach 0.1
    assert solve.row["energy_l0"] < TOL
    assert solve.row["energy_l1"] > 1e3  # the conflict is real: level 1 stays far off


def test_mink_with_weights_reports_its_top_level_error_honestly() -> None:
    problem = conflicting_problem()
    solve = solve_job(Job(problem, parse_method_spec("mink")))
    evaluation = evaluate(problem, solve.result.q)
    assert solve.row["energy_l0"] == pytest.approx(evaluation.level_energy[0], rel=1e-12)
    assert solve.result.level_energy_trace[-1] == pytest.approx(evaluation.level_energy)
    assert solve.row["verified"] == evaluation.converged


def test_joint_limits_are_respected() -> None:
    base = build_paper9()
    model = base.model.copy()
    model.lowerPositionLimit = np.full(model.nq, -0.8)
    model.upperPositionLimit = np.full(model.nq, 0.8)
    robot = Robot("paper9-limited", model, "mm", base.reach, base.frames, "code:test")
    problem = reachable_problem(robot, 4)
    for method in BASELINES:
        solve = solve_job(Job(problem, parse_method_spec(method)))
        assert solve.row["status"] == "converged", (method, solve.row["message"])
        assert solve.row["limit_violation"] <= 1e-9, method


@pytest.mark.parametrize(
    "spec, field",
    [
        ("dls_nullspace:gain=-1", "gain"),
        ("dls_nullspace:damping_factor=-2", "damping_factor"),
        ("hqp:damping_factor=0", "damping_factor"),
        ("hqp:max_step=-0.1", "max_step"),
        ("mink:limit_gain=2", "limit_gain"),
        ("mink:level_weight_ratio=0", "level_weight_ratio"),
    ],
)
def test_bad_parameters_name_the_field(spec: str, field: str) -> None:
    with pytest.raises(MethodParameterError, match=field):
        parse_method_spec(spec).create().solve(paper_problems()[0])


@pytest.mark.parametrize("spec", ["hqp:solver=cvxopt", "mink:priority=soft", "dls_nullspace:x=1"])
def test_unknown_choices_are_refused(spec: str) -> None:
    with pytest.raises(MethodParameterError):
        parse_method_spec(spec)


@pytest.mark.parametrize("method", BASELINES)
def test_paper_tests_reach_v1_below_tolerance_with_defaults(method: str) -> None:
    for problem in paper_problems()[:4]:
        solve = solve_job(Job(problem, parse_method_spec(method)))
        assert solve.row["status"] == "converged", (problem.id, solve.row["message"])
        assert solve.row["iterations"] < problem.max_iter


def test_dls_and_hqp_agree_without_joint_limits() -> None:
    """Same damped lexicographic least squares by two routes (projectors vs QP cascade)."""
    problem = paper_problems()[1]
    dls = solve_job(Job(problem, parse_method_spec("dls_nullspace"), record_traces=True)).result
    hqp = solve_job(Job(problem, parse_method_spec("hqp"), record_traces=True)).result
    assert dls.iterations == hqp.iterations
    np.testing.assert_allclose(dls.level_energy_trace, hqp.level_energy_trace, rtol=1e-6)
