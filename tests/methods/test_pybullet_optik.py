"""pybullet's and optik's IK on ikbench's robots: their kinematics against Pinocchio's,
prepared once per structure, problems outside their capabilities ``not_applicable``, and
every claim judged by the common evaluator."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from _peer_poses import configurations, pinocchio_pose

from ikbench.bench.run.batch import run
from ikbench.bench.run.job import Job
from ikbench.bench.run.plan import default_method_specs
from ikbench.bench.run.solve import solve_start
from ikbench.methods import parse_method_spec
from ikbench.methods.adapters.chain_file import chain_file
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.prepared import PREPARED, prepare_solver
from ikbench.methods.optik import optik_robot, optik_target
from ikbench.methods.pybullet_ik import FK_AGREEMENT, PybulletChain
from ikbench.problems import ROBOTS, Status, build_suite, evaluate, get_robot, paper_problems

FK_TOL = 1e-9  # m and rad, as for the other peers
CHAIN_ROBOTS = [
    (name, frame)
    for name, entry in ROBOTS.items()
    if not entry.floating_base
    for frame in (entry.roles.tool, entry.roles.mid)
]
BOUNDED_ROBOTS = [(n, f) for n, f in CHAIN_ROBOTS if get_robot(n).has_limits]
METHODS = ("pybullet", "optik")

# optik stops on a wall-clock budget: a generous one, so that a loaded machine cannot
# decide what these tests check (the mapping of the query, not the speed)
UNHURRIED = {"pybullet": "pybullet", "optik": "optik:max_time_ms=2000"}


def test_every_bounded_fixed_base_robot_is_checked() -> None:
    assert {n for n, _ in BOUNDED_ROBOTS} == {"panda", "ur5", "g1"}


@pytest.mark.parametrize(("robot_name", "frame"), BOUNDED_ROBOTS)
def test_optik_forward_kinematics_agrees_with_pinocchio(robot_name, frame) -> None:
    robot = get_robot(robot_name)
    chain, solver = chain_file(robot, frame).chain, optik_robot(robot, frame, 1)
    for q in configurations(robot_name):
        expected = pinocchio_pose(robot_name, frame, q)
        got = np.asarray(solver.fk(chain.library_q(q).tolist()))
        assert np.allclose(got[:3, 3], expected.translation, atol=FK_TOL, rtol=0)
        assert np.allclose(got[:3, :3], expected.rotation, atol=FK_TOL, rtol=0)


@pytest.mark.parametrize(("robot_name", "frame"), CHAIN_ROBOTS)
def test_pybullet_forward_kinematics_agrees_with_pinocchio_in_single_precision(
    robot_name, frame
) -> None:
    """pybullet's kinematics is single precision: within 1e-6, not within 1e-9 (so it is
    left out of the default suites)."""
    robot = get_robot(robot_name)
    body = PybulletChain(robot, frame)
    worst = 0.0
    for q in configurations(robot_name):
        expected = pinocchio_pose(robot_name, frame, q)
        position, rotation = body.tip_pose(body.file.chain.library_q(q))
        worst = max(
            worst,
            float(np.max(np.abs(position - expected.translation))),
            float(np.max(np.abs(rotation - expected.rotation))),
        )
    assert worst < FK_AGREEMENT
    assert worst > FK_TOL  # if this fails, pybullet became double precision: add it by default


def test_pybullet_is_not_in_the_default_suites_and_optik_is() -> None:
    specs = default_method_specs("pose")
    assert "optik" in specs and not any(s.startswith("pybullet") for s in specs)


def test_an_optik_target_is_the_same_pose() -> None:
    problem = build_suite("pose", 1, robots=["ur5"])[0]
    transform = np.eye(4)
    transform[:3, :3] = problem.targets[0].rotation
    assert np.allclose(np.asarray(optik_target(transform)), transform, atol=1e-11, rtol=0)


@pytest.mark.parametrize("spec", METHODS)
def test_prepared_once_per_structure_answers_every_problem(spec) -> None:
    problems = build_suite("pose", 3, robots=["ur5"])
    method = parse_method_spec(spec).create()
    solver = prepare_solver(method, problems[0])
    assert solver.split == PREPARED
    for problem in problems:
        result = solver.solve(problem)
        assert result.iterations == 0 and "no per-iteration trace" in result.message
        if result.status == Status.CONVERGED:
            assert evaluate(problem, result.q).target_position_error[0] < 1e-5 * 1000


@pytest.mark.parametrize("robot", ["panda", "ur5"])
@pytest.mark.parametrize("spec", METHODS)
def test_they_solve_poses_and_the_evaluator_decides(spec, robot) -> None:
    problems = build_suite("pose", 6, robots=[robot])
    solves = run(problems, [parse_method_spec(UNHURRIED[spec])], quiet=True)
    rows = [s.row for s in solves]
    assert all(r["status"] not in (Status.ERROR, Status.NOT_APPLICABLE) for r in rows)
    assert all(r["verified"] == (r["status"] == Status.CONVERGED) for r in rows)
    assert any(r["verified"] for r in rows)


@pytest.mark.parametrize("spec", METHODS)
def test_a_position_only_pose_is_solved_for_its_position(spec) -> None:
    problem = build_suite("pose", 1, robots=["ur5"])[0]
    target = dataclasses.replace(problem.targets[0], rotation=None, km=0.0)
    position_only = dataclasses.replace(problem, targets=(target,))
    solve = solve_start(Job(position_only, parse_method_spec(UNHURRIED[spec])))
    assert solve.row["status"] == Status.CONVERGED
    assert solve.row["pos_err_mm_l0"] <= position_only.stopping.position_tol * 1000.0


def test_a_false_success_from_optik_is_caught() -> None:
    """With a tol_f far looser than the rule, optik claims success at a q that misses the
    target; the harness records ``unverified``."""
    problem = build_suite("pose", 1, robots=["panda"])[0]
    solve = solve_start(Job(problem, parse_method_spec("optik:tol_f=10.0,max_time_ms=2000")))
    assert solve.result.status == Status.CONVERGED
    assert not evaluate(problem, solve.result.q).converged
    assert solve.row["status"] == Status.UNVERIFIED and not solve.row["verified"]


def test_problems_outside_their_capabilities_are_not_applicable() -> None:
    """The paper's two-level tests (two frames), a floating base, and for optik a robot
    with unbounded joints (paper9): no solve, no time."""
    floating = build_suite("pose", 1, robots=["g1-floating"])
    unbounded = build_suite("pose", 1, robots=["paper9"])
    variants = [parse_method_spec(spec) for spec in METHODS]
    solves = run([*paper_problems(), *floating, *unbounded], variants, quiet=True)
    for solve in solves:
        refused = solve.job.problem.robot.name != "paper9" or solve.job.variant.name == "optik"
        if refused:
            assert solve.row["status"] == Status.NOT_APPLICABLE, solve.job.problem.id
            assert solve.row["wall_time_s"] == 0
    optik = capabilities_of(parse_method_spec("optik").create())
    assert "bounded joints" in optik.refusal(unbounded[0])


def test_optiks_bound_check_is_structural_so_a_group_asks_it_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The bounds are the robot's: a run of optik on one robot's poses asks its refusal
    once, whether it takes them or refuses them (each refused row still says why)."""
    optik = capabilities_of(parse_method_spec("optik").create())
    asked: list[str] = []
    refusal = type(optik).refusal

    def counted(self: Any, problem: Any) -> str:
        asked.append(problem.robot.name)
        return refusal(self, problem)

    monkeypatch.setattr(type(optik), "refusal", counted)
    bounded, unbounded = (build_suite("pose", 3, robots=[name]) for name in ("panda", "paper9"))
    solves = run([*bounded, *unbounded], [parse_method_spec("optik")], quiet=True)
    statuses = [s.row["status"] == Status.NOT_APPLICABLE for s in solves]
    assert statuses == [False] * 3 + [True] * 3
    assert sorted(asked) == ["panda", "paper9"]
    messages = {s.row["message"] for s in solves[3:]}
    assert len(messages) == 1 and "bounded joints" in messages.pop()
    alone = [solve_start(Job(p, parse_method_spec("optik"))) for p in unbounded]
    assert [s.row["message"] for s in alone] == [s.row["message"] for s in solves[3:]]


def test_an_optik_solver_prepared_before_a_fork_answers_in_the_child() -> None:
    """An optik robot's thread pool does not survive fork: a solver prepared (and used) in
    the parent must load its robot again in a forked worker instead of waiting forever."""
    import os
    import time

    problems = build_suite("pose", 3, robots=["panda"])
    solver = prepare_solver(parse_method_spec("optik").create(), problems[0])
    solver.solve(problems[0])
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: answer one query, report its status, leave at once
        try:
            status = solver.solve(problems[1]).status.value
        except BaseException as exc:  # reported to the parent
            status = f"error: {exc}"
        os.write(write, status.encode())
        os._exit(0)
    os.close(write)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and os.waitpid(pid, os.WNOHANG) == (0, 0):
        time.sleep(0.05)
    else:
        if time.monotonic() >= deadline:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            pytest.fail("optik's solver hung in a forked child")
    answer = os.read(read, 200).decode()
    os.close(read)
    assert answer in {s.value for s in Status}, answer
