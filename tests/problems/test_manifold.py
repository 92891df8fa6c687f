"""Robots whose configurations live on a manifold (continuous joints), URDF loading errors,
the joint-limit policy, and the robot fields of the problem file format, version 2."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ikbench import Problem, Robot, Target, spring_rules
from ikbench.bench.cli import main
from ikbench.bench.results import read_results
from ikbench.methods.framework.driver import LimitPolicy
from ikbench.problems import (
    ProblemDefinitionError,
    ProblemFileError,
    dump_problems,
    example_robot_urdf,
    get_robot,
    load_problems,
)
from ikbench.problems.reference_solver import ReferenceSettings, solve_reference
from ikbench.problems.robot import ExtraFrame
from ikbench.problems.sampling import frame_poses, random_configuration

KINOVA = example_robot_urdf("kinova_description/robots/kinova.urdf")
TOOL = "j2s6s200_end_effector"
METHODS = ("spring_zeta", "multiplier", "dls_nullspace", "mink", "hqp")


@pytest.fixture(scope="module")
def kinova() -> Robot:
    tcp = ExtraFrame("tcp", TOOL, (0.0, 0.0, 0.1))
    return Robot.from_urdf(KINOVA, name="kinova", frames=["tcp"], extra_frames=[tcp])


def test_a_kinova_arm_with_continuous_joints_loads(kinova):
    assert (kinova.nq, kinova.nv) == (9, 6) and not kinova.is_vector_space
    assert kinova.bounds.names == ("j2s6s200_joint_2", "j2s6s200_joint_3", "j2s6s200_joint_5")
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = random_configuration(kinova, rng)
        assert kinova.is_configuration(q, 1e-12)
        b = kinova.bounds
        assert np.all((q[b.q_index] >= b.lower) & (q[b.q_index] <= b.upper))
    tcp = frame_poses(kinova, q)["tcp"].translation
    tool = frame_poses(kinova, q)[TOOL]
    np.testing.assert_allclose(tcp, tool.translation + tool.rotation @ [0, 0, 0.1], atol=1e-12)


@pytest.mark.slow
def test_reachable_kinova_problems_from_a_file_are_solved_by_every_method(kinova, tmp_path):
    rng = np.random.default_rng(3)
    rules = spring_rules(kinova.reach)
    problems = []
    for i in range(3):
        pose = frame_poses(kinova, random_configuration(kinova, rng))["tcp"]
        target = Target("tcp", pose.translation, pose.rotation, rules.kf, rules.km, 0)
        q0 = random_configuration(kinova, rng)
        problems.append(Problem(f"kinova/{i:03d}", kinova, (target,), q0, max_iter=300))
    path = dump_problems(problems, tmp_path / "kinova.yaml")
    assert [p.content_hash() for p in load_problems(path)] == [p.content_hash() for p in problems]
    args = ["run", "--quiet", "--no-reference", "--problems", str(path), "--out", str(tmp_path)]
    assert main([*args, *(a for m in METHODS for a in ("--method", m))]) == 0
    rows = read_results(tmp_path / "results.csv")
    assert len(rows) == len(problems) * len(METHODS)
    assert rows["verified"].all(), rows.loc[~rows["verified"], ["problem_id", "method", "status"]]
    assert (rows["dof"] == 6).all()
    for q in rows["q_final_rad"]:
        assert kinova.is_configuration(q, 1e-9)


def test_a_q0_off_the_manifold_and_a_result_off_it_are_refused(kinova):
    target = Target("tcp", [0.3, 0.0, 0.4])
    with pytest.raises(ProblemDefinitionError, match=r"q0.*unit norm"):
        Problem("bad", kinova, (target,), np.zeros(kinova.nq))
    assert not kinova.is_configuration(np.full(kinova.nq, 0.5))


def test_the_limit_policy_clamps_or_wraps_bounded_joints():
    ur5 = dataclasses.replace(get_robot("ur5"), wrap_joints=("shoulder_pan_joint",))
    assert ur5.bounds.wrap.tolist() == [True] + [False] * 5
    policy = LimitPolicy(ur5)
    q = np.array([np.pi + 0.5, 4.0, 0.1, 0.2, 0.3, 0.4])
    policy.apply(q)
    np.testing.assert_allclose(q[:2], [-np.pi + 0.5, np.pi])  # wrapped by 2 pi; clamped
    jacobian = np.ones((6, 6))
    policy.zero_clamped_columns(jacobian)
    assert jacobian.sum(axis=0).tolist() == [6, 0, 6, 6, 6, 6]  # only the clamped column
    with pytest.raises(ProblemDefinitionError, match="cannot wrap"):
        dataclasses.replace(get_robot("panda"), wrap_joints=("panda_joint4",))


def test_unknown_frames_and_broken_urdfs_name_the_cause_and_print_nothing(tmp_path, capfd):
    with pytest.raises(ProblemDefinitionError, match="has no frame 'nose'; frames: universe"):
        Robot.from_urdf(KINOVA, frames=["nose"])
    broken = tmp_path / "broken.urdf"
    broken.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                      '<parent link="a"/><child link="b"/></joint></robot>')  # fmt: skip
    with pytest.raises(ProblemDefinitionError, match=r"broken.urdf is not a valid URDF: .*limits"):
        Robot.from_urdf(broken)
    empty = tmp_path / "empty.urdf"
    empty.write_text("")
    with pytest.raises(ProblemDefinitionError, match=r"empty\.urdf is not a valid URDF"):
        Robot.from_urdf(empty)
    assert capfd.readouterr().err == ""


def _document(version: int, robot: dict) -> dict:
    return {
        "format": "ikbench-problems",
        "version": version,
        "problems": [
            {
                "id": "mine/panda",
                "robot": robot,
                "q0": [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0],
                "springs": "paper",
                "targets": [{"frame": "tcp", "level": 0, "position": [0.5, 0.0, 0.4]}],
                "stopping": {"position_tol": 1.0e-4, "levels": [0]},
            }
        ],
    }


def test_version_2_robots_have_frames_locked_values_and_limit_policies(tmp_path):
    urdf = example_robot_urdf("panda_description/urdf/panda.urdf")
    robot = {
        "urdf": str(urdf),
        "name": "my-panda",
        "frames": ["tcp"],
        "locked_joints": {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
        "extra_frames": [{"name": "tcp", "parent": "panda_hand", "translation": [0, 0, 0.2]}],
        "limit_policy": {"panda_joint1": "clamp"},
    }
    path = tmp_path / "v2.yaml"
    path.write_text(yaml.safe_dump(_document(2, robot)))
    (problem,) = load_problems(path)
    loaded = problem.robot
    assert loaded.nq == 7 and dict(loaded.locked_joints)["panda_finger_joint1"] == 0.02
    hand = frame_poses(loaded, problem.q0)["panda_hand"]
    tcp = frame_poses(loaded, problem.q0)["tcp"]
    np.testing.assert_allclose(tcp.translation, hand.act(np.array([0, 0, 0.2])), atol=1e-12)
    finger = loaded.model.frames[loaded.frame_id("panda_leftfinger")].placement.translation
    neutral = get_robot("panda").model.frames[get_robot("panda").frame_id("panda_leftfinger")]
    moved = np.linalg.norm(finger - neutral.placement.translation)
    assert abs(moved - 0.02) < 1e-12  # the finger frozen 2 cm open, not at neutral
    again = load_problems(dump_problems([problem], tmp_path / "again.yaml"))[0]
    assert again.content_hash() == problem.content_hash() != _without_extras(problem, tmp_path)
    path.write_text(yaml.safe_dump(_document(1, robot)))
    with pytest.raises(ProblemFileError, match="extra_frames: needs 'version: 2'"):
        load_problems(path)
    robot["limit_policy"] = {"no_such_joint": "wrap"}
    path.write_text(yaml.safe_dump(_document(2, robot)))
    with pytest.raises(ProblemFileError, match=r"robot\.limit_policy: unknown joints"):
        load_problems(path)


def _without_extras(problem: Problem, tmp_path) -> str:
    """The hash of the same problem on the robot locked at neutral (a different robot)."""
    robot = dataclasses.replace(problem.robot, locked_joints=())
    return dataclasses.replace(problem, robot=robot).content_hash()


def test_version_1_files_still_load(tmp_path):
    robot = {"name": "panda", "length_unit": "m"}
    document = _document(1, robot)
    document["problems"][0]["targets"][0]["frame"] = "panda_hand_tcp"
    path = tmp_path / "v1.yaml"
    path.write_text(yaml.safe_dump(document))
    (problem,) = load_problems(path)
    assert problem.robot is get_robot("panda")
    assert pin.isNormalized(problem.robot.model, problem.q0)


def test_the_reference_solver_works_in_the_chart_of_a_manifold(kinova):
    rng = np.random.default_rng(5)
    rules = spring_rules(kinova.reach)
    pose = frame_poses(kinova, random_configuration(kinova, rng))["tcp"]
    elbow = frame_poses(kinova, random_configuration(kinova, rng))["j2s6s200_link_4"]
    targets = (
        Target("tcp", pose.translation, pose.rotation, rules.kf, rules.km, 0),
        Target("j2s6s200_link_4", elbow.translation, None, rules.kf, 0.0, 1),
    )
    problem = Problem("kinova/conflict", kinova, targets, random_configuration(kinova, rng))
    reference = solve_reference(problem, ReferenceSettings(n_starts=2, max_iter=100))
    assert reference.level_energy[0] < 1e-12 and np.isfinite(reference.level_energy[1])
    assert kinova.is_configuration(reference.q, 1e-9)
