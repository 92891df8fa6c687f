"""Bad input is refused when the problem is built, with an error naming the field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ikbench.problems import (
    Problem,
    ProblemDefinitionError,
    StoppingRule,
    Target,
    UnknownFrameError,
    build_suite,
    evaluate,
    get_robot,
    paper_problems,
    spring_rules,
)
from ikbench.problems.sampling import mid_configuration


@pytest.fixture
def good() -> Problem:
    return paper_problems()[0]


def rebuild(problem: Problem, **changes: object) -> Problem:
    return dataclasses.replace(problem, **changes)


def test_unknown_frame_names_the_target(good: Problem) -> None:
    bad = dataclasses.replace(good.targets[1], frame="link42_centre")
    with pytest.raises(UnknownFrameError, match=r"targets\[1\]\.frame.*link42_centre"):
        rebuild(good, targets=(good.targets[0], bad))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_target_position(value: float) -> None:
    with pytest.raises(ProblemDefinitionError, match=r"position.*finite") as info:
        Target("ee", [0.0, value, 1.0])
    assert info.value.field.endswith("position")


def test_wrong_length_position() -> None:
    with pytest.raises(ProblemDefinitionError, match=r"position.*3 components"):
        Target("ee", [0.0, 1.0])


@pytest.mark.parametrize(
    "rotation",
    [
        np.diag([1.0, 1.0, 1.1]),  # not orthonormal
        np.diag([1.0, 1.0, -1.0]),  # a reflection, det -1
        np.ones((3, 3)),
        np.eye(2),
    ],
)
def test_rotation_must_be_a_rotation(rotation: np.ndarray) -> None:
    with pytest.raises(ProblemDefinitionError, match=r"rotation") as info:
        Target("ee", [0.0, 0.0, 1.0], rotation, km=1.0)
    assert info.value.field == "target.rotation"


@pytest.mark.parametrize("field", ["kf", "km"])
def test_negative_springs(field: str) -> None:
    with pytest.raises(ProblemDefinitionError, match=rf"{field}.*>= 0"):
        Target("ee", [0.0, 0.0, 1.0], np.eye(3), **{field: -1.0})


def test_position_only_target_cannot_have_a_torsion_spring() -> None:
    with pytest.raises(ProblemDefinitionError, match="km"):
        Target("ee", [0.0, 0.0, 1.0], None, km=1.0)


def test_a_target_with_a_rotation_needs_its_torsion_spring_given() -> None:
    with pytest.raises(ProblemDefinitionError, match="km: required for a target with a") as info:
        Target("ee", [0.0, 0.0, 1.0], np.eye(3), kf=2.0)
    assert info.value.field == "target.km"
    with pytest.raises(ProblemDefinitionError, match="got none or NaN"):
        Target("ee", [0.0, 0.0, 1.0], np.eye(3), km=float("nan"))  # NaN is no spring either
    assert Target("ee", [0.0, 0.0, 1.0], np.eye(3), km=0.0).km == 0.0  # none, on purpose
    assert Target("ee", [0.0, 0.0, 1.0]).km == 0.0  # position-only: none by default


@pytest.mark.parametrize("size", [8, 10])
def test_q0_of_the_wrong_size(good: Problem, size: int) -> None:
    with pytest.raises(ProblemDefinitionError, match=rf"q0: must have 9 entries.*\({size},\)"):
        rebuild(good, q0=np.zeros(size))


def test_non_finite_q0(good: Problem) -> None:
    q0 = np.zeros(9)
    q0[3] = np.nan
    with pytest.raises(ProblemDefinitionError, match="q0: must be finite"):
        rebuild(good, q0=q0)


def test_levels_must_be_contiguous(good: Problem) -> None:
    skipped = dataclasses.replace(good.targets[1], level=2)
    with pytest.raises(ProblemDefinitionError, match="contiguous"):
        rebuild(good, targets=(good.targets[0], skipped))


def test_stopping_rule_validation(good: Problem) -> None:
    with pytest.raises(ProblemDefinitionError, match="energy_tol"):
        StoppingRule(energy_tol=-1.0)
    with pytest.raises(ProblemDefinitionError, match=r"stopping\.levels"):
        rebuild(good, stopping=StoppingRule(energy_tol=0.1, levels=(3,)))


def test_problem_error_names_the_problem(good: Problem) -> None:
    with pytest.raises(ProblemDefinitionError, match=r"problem 'paper/test1': max_iter"):
        rebuild(good, max_iter=-5)


def test_valid_problem_is_immutable(good: Problem) -> None:
    with pytest.raises(ValueError, match="read-only"):
        good.q0[0] = 1.0
    assert get_robot("paper9") is good.robot


def test_a_targets_arrays_are_read_only_copies(good: Problem) -> None:
    """Changing a target in place raises (its query values are cached by identity), and the
    arrays it was made from stay the caller's, writeable."""
    position, rotation = np.array([1.0, 2.0, 3.0]), np.eye(3)
    target = Target(frame=good.targets[0].frame, position=position, rotation=rotation, km=1.0)
    for array in (target.position, target.rotation):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    position[0] = rotation[0, 0] = 5.0
    assert target.position[0] == 1.0 and target.rotation[0, 0] == 1.0


def test_defaults_come_from_the_robot_not_from_the_papers_millimetres() -> None:
    """A 7-joint arm in metres built without a stopping rule: 0.1 mm and 0.01 deg in metres on
    every level, Eq. 38 damping for its reach, and no false convergence at q0."""
    robot = get_robot("panda")
    tcp = Target("panda_hand_tcp", [0.5, 0.2, 0.4], np.eye(3), kf=1.0, km=1.0, level=0)
    elbow = Target("panda_link4", [0.3, 0.0, 0.6], None, kf=1.0, km=0.0, level=1)
    problem = Problem("mine/panda", robot, (tcp, elbow), mid_configuration(robot))
    assert problem.stopping == StoppingRule(
        position_tol=1e-4, orientation_tol_deg=0.01, levels=(0, 1)
    )
    assert problem.damping == spring_rules(robot.reach).delta
    assert not evaluate(problem, problem.q0).converged
    with pytest.raises(ProblemDefinitionError, match="at least one tolerance"):
        StoppingRule()


def test_a_start_outside_the_joint_limits_is_refused_naming_the_joint() -> None:
    # the Panda's zero is outside joint 4's range [-3.07, -0.07] rad: methods met it
    # differently (clamped after a step, pink raised, TRAC-IK left other joints there and
    # the evaluator then refused every answer), so no method is asked to start there
    robot = get_robot("panda")
    tcp = Target("panda_hand_tcp", [0.5, 0.2, 0.4], np.eye(3), kf=1.0, km=1.0, level=0)
    with pytest.raises(
        ProblemDefinitionError, match=r"q0: entry 3 \(joint 'panda_joint4'\) = 0 is outside"
    ):
        Problem("mine/panda", robot, (tcp,), np.zeros(robot.nq))
    q0 = mid_configuration(robot)
    q0[3] = robot.upper_limits[3] + 5e-7  # within the evaluator's tolerance
    assert Problem("mine/panda", robot, (tcp,), q0).q0[3] == q0[3]
    q0[[1, 3]] = 5.0  # two joints out: the first named, the count given
    with pytest.raises(ProblemDefinitionError, match=r"entry 1 .*\(and 1 more joint\(s\)\)"):
        Problem("mine/panda", robot, (tcp,), q0)


def test_a_wrapping_joints_start_is_taken_modulo_a_full_turn() -> None:
    problem = build_suite("pose", 1, robots=["ur5"])[0]  # the UR5's joints wrap
    q0 = np.array(problem.q0)
    q0[0] += 4 * np.pi
    assert dataclasses.replace(problem, q0=q0).q0[0] == q0[0]  # the same posture: taken
