"""The default limit policy: on the built-in robots a revolute joint whose range
spans at least 2 pi wraps modulo 2 pi into its range; every other bounded joint clamps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ikbench.methods import parse_method_spec
from ikbench.methods.framework.driver import LimitPolicy
from ikbench.problems import ROBOTS, Robot, build_suite, evaluate, get_robot
from ikbench.problems.files import dump_problems, load_problems
from ikbench.problems.robot_data import example_robot_urdf

UR5_2PI = "ur_description/urdf/ur5_robot.urdf"  # the UR5 with +-2 pi limits


@pytest.mark.parametrize("name", list(ROBOTS))
def test_built_in_robots_wrap_exactly_their_full_turn_revolute_joints(name) -> None:
    robot = get_robot(name)
    b = robot.bounds
    full_turn = [
        n for n, lo, up in zip(b.names, b.lower, b.upper, strict=True) if up - lo >= 2 * math.pi
    ]
    assert list(robot.wrap_joints) == full_turn
    assert b.wrap.tolist() == [n in full_turn for n in b.names]


def test_the_ur5s_pi_joints_wrap_and_the_pandas_clamp() -> None:
    ur5, panda = get_robot("ur5"), get_robot("panda")
    assert len(ur5.wrap_joints) == ur5.nv and not panda.wrap_joints
    policy = LimitPolicy(ur5)
    q = np.array([math.pi + 0.5, -math.pi - 0.25, 0.1, 7.0, 0.3, 0.4])
    policy.apply(q)
    np.testing.assert_allclose(q[:4], [-math.pi + 0.5, math.pi - 0.25, 0.1, 7.0 - 2 * math.pi])
    jacobian = np.ones((6, 6))
    policy.zero_clamped_columns(jacobian)
    assert (jacobian == 1).all()  # a wrapped joint keeps its column
    q = np.full(panda.nq, 10.0)
    LimitPolicy(panda).apply(q)
    np.testing.assert_allclose(q, panda.upper_limits)


def test_a_two_pi_range_joint_wraps_into_its_range() -> None:
    robot = Robot.from_urdf(example_robot_urdf(UR5_2PI), frames=["tool0"])
    assert robot.full_turn_joints == robot.joint_names  # +-2 pi: a range of 4 pi
    wrapping = dataclasses.replace(robot, wrap_joints=robot.full_turn_joints)
    q = np.array([2 * math.pi + 0.5, -2 * math.pi - 0.5, 0, 0, 0, 0])
    LimitPolicy(wrapping).apply(q)
    np.testing.assert_allclose(q[:2], [0.5 - 2 * math.pi, -0.5])  # lower + (x - lower) mod 2 pi
    assert (np.abs(q) <= 2 * math.pi).all()


def test_wrapping_lets_a_ur5_solve_cross_pi() -> None:
    """The same pose problems on the UR5 with its default (wrap) and with every joint clamped:
    a solve that crosses +-pi is only possible when wrapping, and then stays in range."""
    problems = build_suite("pose-random-start", 6, robots=["ur5"])
    clamped_robot = dataclasses.replace(problems[0].robot, wrap_joints=())
    variant = parse_method_spec("spring_zeta")
    crossed = 0
    for problem in problems:
        wrapped = variant.create().solve(problem)
        clamped = variant.create().solve(dataclasses.replace(problem, robot=clamped_robot))
        assert np.all(np.abs(wrapped.q) <= math.pi + 1e-12)
        assert np.all(np.abs(clamped.q) <= math.pi + 1e-12)
        crossed += not np.allclose(wrapped.q, clamped.q)
    assert crossed > 0  # the policy makes a difference on some problem


def test_a_problem_file_can_clamp_a_joint_that_wraps_by_default(tmp_path) -> None:
    document = {
        "format": "ikbench-problems",
        "version": 2,
        "problems": [
            {
                "id": "mine/ur5",
                "robot": {"name": "ur5", "limit_policy": {"shoulder_pan_joint": "clamp"}},
                "q0": [0.0] * 6,
                "springs": "paper",
                "targets": [{"frame": "tool0", "level": 0, "position": [0.3, 0.2, 0.4]}],
                "stopping": {"position_tol": 1.0e-4, "levels": [0]},
            }
        ],
    }
    path = tmp_path / "ur5.yaml"
    path.write_text(yaml.safe_dump(document))
    (problem,) = load_problems(path)
    assert problem.robot.bounds.wrap.tolist() == [False] + [True] * 5
    again = load_problems(dump_problems([problem], tmp_path / "again.yaml"))[0]
    assert again.robot.wrap_joints == problem.robot.wrap_joints
    assert again.content_hash() == problem.content_hash()
    document["problems"][0]["robot"] = {"name": "ur5"}
    path.write_text(yaml.safe_dump(document))
    assert load_problems(path)[0].robot is get_robot("ur5")  # the default: all six wrap


def _pose_problem(robot_name: str, q_solution: np.ndarray):
    """A one-target problem whose target is the tool pose at ``q_solution``."""
    problem = build_suite("pose", count=1, robots=[robot_name])[0]
    robot = problem.robot
    target = problem.targets[0]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q_solution)
    placement = data.oMf[robot.frame_id(target.frame)]
    moved = dataclasses.replace(target, position=placement.translation, rotation=placement.rotation)
    return dataclasses.replace(problem, targets=(moved,))


def test_the_evaluator_refuses_a_solution_outside_the_limits() -> None:
    panda = get_robot("panda")
    q = 0.5 * (panda.lower_limits + panda.upper_limits)
    q[0] = panda.upper_limits[0] + 0.05  # the target's own configuration is out of range
    problem = _pose_problem("panda", q)
    outside = evaluate(problem, q)
    assert outside.target_position_error.max() < 1e-12  # the pose is exact ...
    assert outside.limit_violation == pytest.approx(0.05)
    assert not outside.converged  # ... but it is not a solution


def test_a_wrapping_joint_is_within_its_limits_modulo_two_pi() -> None:
    ur5 = get_robot("ur5")
    q = np.array([0.3, -1.0, 1.2, -0.4, 0.8, 0.2])
    problem = _pose_problem("ur5", q)
    turned = q.copy()
    turned[0] += 2 * math.pi  # the same posture, outside [-pi, pi]
    evaluation = evaluate(problem, turned)
    assert evaluation.limit_violation == 0.0 and evaluation.converged
    assert ur5.wrap_joints
