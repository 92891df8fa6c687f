"""Continuous joints for the peers: a joint whose Pinocchio q is a (cos, sin) pair is one
angle to the Toolbox, TRAC-IK and pybullet, and the same pair in roboplan's scene (OInK,
SimpleIk), on the Kinova Jaco 2 of example-robot-data, loaded from its URDF as a user's
robot (three of its six joints are continuous). Their kinematics agree with Pinocchio's,
the angle maps both ways, and their answers are judged by the common evaluator."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import pytracik

from ikbench.bench.run.batch import run
from ikbench.methods import parse_method_spec
from ikbench.methods.adapters.roboplan_scene import roboplan_scene
from ikbench.methods.adapters.rtb_model import rtb_ets
from ikbench.methods.adapters.serial_chain import serial_chain
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.pybullet_ik import FK_AGREEMENT, PybulletChain
from ikbench.methods.tracik import tracik_solver
from ikbench.problems import Problem, Robot, Status, StoppingRule, Target, spring_rules
from ikbench.problems.robot import ExtraFrame
from ikbench.problems.robot_data import example_robot_urdf
from ikbench.problems.sampling import random_configuration

FK_TOL = 1e-9  # m and rad, as for the built-in robots
TIP = "j2s6s200_end_effector"  # a link of the file: the libraries load the file itself
TCP = "tcp"  # an added frame: they load a URDF generated from the Pinocchio model
TAKING = ("rtb_lm", "rtb_nr", "rtb_gn", "tracik", "pybullet", "oink", "simple_ik")
REFUSING = ("optik",)  # optik loads no unbounded joint


@pytest.fixture(scope="module")
def kinova() -> Robot:
    return Robot.from_urdf(
        example_robot_urdf("kinova_description/robots/kinova.urdf"),
        name="kinova",
        frames=[TIP, TCP],
        extra_frames=[ExtraFrame(TCP, TIP, (0.0, 0.02, 0.1))],
    )


def _configurations(robot: Robot, count: int = 6) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    return [random_configuration(robot, rng) for _ in range(count)]


def _pose(robot: Robot, frame: str, q: np.ndarray) -> pin.SE3:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.frame_id(frame)].copy()


def _assert_same_pose(got: np.ndarray, expected: pin.SE3, tol: float = FK_TOL) -> None:
    np.testing.assert_allclose(got[:3, 3], expected.translation, atol=tol, rtol=0)
    np.testing.assert_allclose(got[:3, :3], expected.rotation, atol=tol, rtol=0)


def test_the_robot_has_continuous_joints_on_the_chain(kinova: Robot) -> None:
    assert not kinova.is_vector_space
    for frame in (TIP, TCP):
        chain = serial_chain(kinova, frame)
        assert chain.circle.tolist() == [0, 3, 5]
        assert np.all(np.isinf(chain.lower[chain.circle]))
        assert np.all(np.isfinite(np.delete(chain.lower, chain.circle)))
    assert serial_chain(kinova, TIP).from_source and not serial_chain(kinova, TCP).from_source


def test_a_continuous_joint_is_its_angle_and_back(kinova: Robot) -> None:
    chain = serial_chain(kinova, TIP)
    for q in _configurations(kinova):
        angles = chain.library_q(q)
        assert angles.shape == (chain.n,)
        cos_at = chain.q_index[chain.circle]
        np.testing.assert_allclose(np.cos(angles[chain.circle]), q[cos_at], atol=1e-15)
        np.testing.assert_allclose(np.sin(angles[chain.circle]), q[cos_at + 1], atol=1e-15)
        np.testing.assert_allclose(chain.robot_q(angles, q), q, atol=1e-15, rtol=0)
    # an angle beyond a turn comes back as the same point of the circle
    q = _configurations(kinova, 1)[0]
    turned = chain.library_q(q)
    turned[chain.circle] += 2 * np.pi
    np.testing.assert_allclose(chain.robot_q(turned, q), q, atol=1e-12, rtol=0)


@pytest.mark.parametrize("frame", [TIP, TCP])
def test_robotics_toolbox_kinematics_agree_with_pinocchio(kinova: Robot, frame: str) -> None:
    chain, ets = serial_chain(kinova, frame), rtb_ets(kinova, frame)
    for q in _configurations(kinova):
        _assert_same_pose(np.asarray(ets.fkine(chain.library_q(q)).A), _pose(kinova, frame, q))


@pytest.mark.parametrize("frame", [TIP, TCP])
def test_tracik_kinematics_agree_with_pinocchio(kinova: Robot, frame: str) -> None:
    chain = serial_chain(kinova, frame)
    solver = tracik_solver(kinova, frame, 0.005, 1e-6, "Speed")
    for q in _configurations(kinova):
        got = np.asarray(pytracik.fk(solver, chain.library_q(q)))
        _assert_same_pose(got, _pose(kinova, frame, q))


@pytest.mark.parametrize("frame", [TIP, TCP])
def test_pybullet_kinematics_agree_with_pinocchio(kinova: Robot, frame: str) -> None:
    body = PybulletChain(kinova, frame)
    for q in _configurations(kinova):
        position, rotation = body.tip_pose(body.file.chain.library_q(q))
        expected = _pose(kinova, frame, q)
        np.testing.assert_allclose(position, expected.translation, atol=FK_AGREEMENT, rtol=0)
        np.testing.assert_allclose(rotation, expected.rotation, atol=FK_AGREEMENT, rtol=0)


def test_roboplans_scene_takes_the_robots_q_as_it_is(kinova: Robot) -> None:
    """roboplan's scene is built on Pinocchio too: its q holds each continuous joint as the
    same (cos, sin) pair, so the robot's q goes in unchanged."""
    scene = roboplan_scene(kinova, [TIP, TCP])
    assert scene.scene.getCurrentJointPositions().size == kinova.nq == 9
    for q in _configurations(kinova):
        for frame in (TIP, TCP):
            _assert_same_pose(
                np.asarray(scene.scene.forwardKinematics(q, frame)), _pose(kinova, frame, q)
            )


def _pose_problems(robot: Robot, count: int = 6) -> list[Problem]:
    """Reachable full poses of the tip from configurations within the limits, q0 another."""
    rules, problems = spring_rules(robot.reach), []
    configurations = _configurations(robot, 2 * count)
    for k in range(count):
        goal = _pose(robot, TIP, configurations[2 * k])
        target = Target(TIP, goal.translation, goal.rotation, rules.kf, rules.km, 0)
        problems.append(
            Problem(
                id=f"kinova/{k}",
                robot=robot,
                targets=(target,),
                q0=configurations[2 * k + 1],
                stopping=StoppingRule(position_tol=1e-4, orientation_tol_deg=0.01),
                max_iter=500,
            )
        )
    return problems


def test_which_libraries_take_continuous_joints(kinova: Robot) -> None:
    problem = _pose_problems(kinova, 1)[0]
    for spec in TAKING:
        assert capabilities_of(parse_method_spec(spec).create()).refusal(problem) == ""
    for spec in REFUSING:
        refusal = capabilities_of(parse_method_spec(spec).create()).refusal(problem)
        assert "continuous joints" in refusal


# the wall-clock budgets generous, so that a loaded machine cannot decide what these tests
# check (the mapping of the joints, not the speed)
UNHURRIED = ["rtb_nr", "tracik:timeout_ms=2000", "oink", "simple_ik:max_time_ms=2000"]


@pytest.mark.parametrize("spec", UNHURRIED)
def test_they_solve_poses_and_the_evaluator_decides(kinova: Robot, spec: str) -> None:
    problems = _pose_problems(kinova)
    solves = run(problems, [parse_method_spec(spec)], quiet=True)
    rows = [s.row for s in solves]
    assert all(r["status"] not in (Status.ERROR, Status.NOT_APPLICABLE) for r in rows)
    assert all(r["verified"] == (r["status"] == Status.CONVERGED) for r in rows)
    assert sum(r["verified"] for r in rows) >= len(rows) // 2
    for solve in solves:  # every answer a configuration on the manifold
        q = np.asarray(solve.row["q_final_rad"])
        pairs = q[serial_chain(kinova, TIP).q_index[[0, 3, 5], None] + [0, 1]]
        np.testing.assert_allclose(np.hypot(pairs[:, 0], pairs[:, 1]), 1.0, atol=1e-9)
