"""Built-in robots: example-robot-data located through the package, plain joints, limits."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ikbench.problems import (
    FAMILIES,
    ROBOTS,
    example_robot_data_dir,
    example_robot_urdf,
    get_robot,
)

URDF_ROBOTS = {name: entry for name, entry in ROBOTS.items() if entry.urdf is not None}

PLAIN_JOINTS = ("JointModelR", "JointModelP")  # revolute (any axis) and prismatic


def test_example_robot_data_is_found_through_the_installed_distribution():
    root = example_robot_data_dir()
    dist = metadata.distribution("example-robot-data")
    located = {Path(str(f.locate())).resolve() for f in dist.files or []}
    for spec in URDF_ROBOTS.values():
        path = example_robot_urdf(spec.urdf)
        assert path.resolve() in located
        assert path.is_relative_to(root)


@pytest.mark.parametrize("name", sorted(URDF_ROBOTS))
def test_urdf_robots_load_with_limits_and_plain_joints(name):
    robot = get_robot(name)
    assert robot.length_unit == "m"
    joints = robot.model.joints[1:]
    if URDF_ROBOTS[name].floating_base:  # a free-flyer root: 7 coordinates, 6 rates
        assert joints[0].shortname() == "JointModelFreeFlyer" and robot.has_floating_base
        assert robot.model.nq == robot.model.nv + 1
        joints = joints[1:]
    else:
        assert robot.model.nq == robot.model.nv and not robot.has_floating_base
    assert robot.has_limits
    bounds = robot.bounds
    assert bounds.q_index.size == len(joints)  # every actuated joint is bounded
    assert np.all(np.isfinite(bounds.lower)) and np.all(np.isfinite(bounds.upper))
    assert np.all(bounds.lower < bounds.upper)
    for joint in joints:
        assert joint.shortname().startswith(PLAIN_JOINTS), joint.shortname()
    assert robot.source == f"example-robot-data:{URDF_ROBOTS[name].urdf}"
    assert 0.3 < robot.reach < 2.0  # metres: a sanity range for arms and an upper body


def test_locked_joints_are_removed():
    assert get_robot("panda").nq == 7
    assert not any("finger" in j for j in get_robot("panda").joint_names)
    assert get_robot("ur5").nq == 6
    g1 = get_robot("g1")
    assert g1.nq == 17 and not any(k in j for j in g1.joint_names for k in ("hip", "knee", "ankle"))


def test_every_family_lays_out_targets_on_frames_each_robot_has():
    for family in FAMILIES.values():
        for name in family.robots:
            robot = get_robot(name)
            for spec in family.layout(ROBOTS[name], robot):
                robot.frame_id(spec.frame)
            singular = ROBOTS[name].singular_q0_rad
            assert singular is None or len(singular) == robot.nq


def test_multi_end_effector_robot_moves_both_hands_independently():
    robot = get_robot("g1")
    data = robot.model.createData()
    q = np.zeros(robot.nq)
    pin.framesForwardKinematics(robot.model, data, q)
    left = data.oMf[robot.frame_id("left_rubber_hand")].translation.copy()
    right = data.oMf[robot.frame_id("right_rubber_hand")].translation.copy()
    q[robot.joint_names.index("right_elbow_joint")] = 1.0
    pin.framesForwardKinematics(robot.model, data, q)
    assert np.allclose(data.oMf[robot.frame_id("left_rubber_hand")].translation, left)
    assert not np.allclose(data.oMf[robot.frame_id("right_rubber_hand")].translation, right)


def test_a_urdf_whose_link_and_joint_share_a_name_loads_and_solves():
    from ikbench.methods import parse_method_spec
    from ikbench.problems import Problem, Robot, Target, evaluate, spring_rules
    from ikbench.problems.robot import estimate_reach
    from ikbench.problems.sampling import frame_poses, random_configuration

    # example-robot-data's Unitree Z1 (not a shipped robot): a link and a joint are both
    # "gripperStator", which pin.Model.getFrameId refuses without a frame type
    robot = Robot.from_urdf(example_robot_urdf("z1_description/urdf/z1.urdf"), name="z1")
    model = robot.model
    assert sum(f.name == "gripperStator" for f in model.frames) > 1
    assert robot.reach == estimate_reach(model, [f.name for f in model.frames]) > 0
    q = random_configuration(robot, np.random.default_rng(0))
    pose = frame_poses(robot, q)["gripperStator"]
    rules = spring_rules(robot.reach)
    target = Target("gripperStator", pose.translation, pose.rotation, rules.kf, rules.km, 0)
    problem = Problem("z1/000", robot, (target,), q + 0.1, max_iter=300)
    result = parse_method_spec("spring_zeta").create().solve(problem)
    assert evaluate(problem, result.q).converged
