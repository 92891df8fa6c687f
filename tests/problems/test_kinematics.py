"""paper9's kinematics: Pinocchio against a hand-written FK, Jacobians against finite
differences, and the block structure of J2 noted in Section 2."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from ikbench.problems import StoppingRule, TaskStack, build_suite, get_robot, paper_problems

LINK_MM = 200.0


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def hand_fk(q: np.ndarray, stop_after_joint: int, extra_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the point ``extra_mm`` along z after joint ``stop_after_joint`` (independent)."""
    R, p = np.eye(3), np.array([0.0, 0.0, LINK_MM])  # top of the base column
    for k in range(1, stop_after_joint + 1):
        if k > 1:
            p = p + R @ np.array([0.0, 0.0, LINK_MM])
        R = R @ (rot_y(q[k - 1]) if k % 2 == 0 else rot_z(q[k - 1]))
    return p + R @ np.array([0.0, 0.0, extra_mm]), R


@pytest.mark.parametrize("seed", range(10))
def test_pinocchio_fk_matches_hand_written_fk(seed: int) -> None:
    robot = get_robot("paper9")
    model, data = robot.model, robot.model.createData()
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, robot.nq)
    pin.framesForwardKinematics(model, data, q)
    for frame, joint, extra in [("ee", 9, LINK_MM), ("link6_centre", 5, LINK_MM / 2)]:
        position, rotation = hand_fk(q, joint, extra)
        placement = data.oMf[model.getFrameId(frame)]
        np.testing.assert_allclose(placement.translation, position, atol=1e-9)
        np.testing.assert_allclose(placement.rotation, rotation, atol=1e-12)


def test_paper9_geometry() -> None:
    robot = get_robot("paper9")
    assert robot.nq == 9
    assert robot.reach == 2000.0
    assert robot.length_unit == "mm"
    assert not robot.has_limits
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.zeros(9))
    np.testing.assert_allclose(data.oMf[robot.frame_id("ee")].translation, [0, 0, 2000])
    np.testing.assert_allclose(data.oMf[robot.frame_id("link6_centre")].translation, [0, 0, 1100])


@pytest.mark.parametrize("seed", range(5))
def test_stacked_jacobian_matches_finite_differences(seed: int) -> None:
    """J maps dq to [dp; omega] in the world frame (Eq. 3, 5): e(q + h) ~ e(q) - J h."""
    problem = paper_problems()[seed % 4]
    stack = TaskStack(problem)
    q = np.random.default_rng(seed).uniform(-1.5, 1.5, problem.robot.nq)
    stack.update(q)
    J = stack.J.copy()
    step = 1e-6
    model, data = problem.robot.model, problem.robot.model.createData()
    for i in range(problem.robot.nq):
        dq = np.zeros(problem.robot.nq)
        dq[i] = step
        columns = []
        for target in problem.targets:
            fid = model.getFrameId(target.frame)
            pin.framesForwardKinematics(model, data, q + dq)
            plus = data.oMf[fid].copy()
            pin.framesForwardKinematics(model, data, q - dq)
            minus = data.oMf[fid].copy()
            velocity = (plus.translation - minus.translation) / (2 * step)
            omega = pin.log3(plus.rotation @ minus.rotation.T) / (2 * step)
            columns.append(velocity if target.rotation is None else np.r_[velocity, omega])
        np.testing.assert_allclose(J[:, i], np.concatenate(columns), rtol=1e-6, atol=1e-5)


def test_link6_jacobian_block_structure() -> None:
    """Section 2: joints 6-9 do not move the centre of the sixth link (columns 6-9 zero)."""
    problem = paper_problems()[0]
    stack = TaskStack(problem)
    rng = np.random.default_rng(7)
    for _ in range(5):
        stack.update(rng.uniform(-np.pi, np.pi, problem.robot.nq))
        j2 = stack.J[6:9]  # target 2 rows (position only)
        assert np.all(j2[:, 5:] == 0.0)
        assert np.linalg.norm(j2[:, :5]) > 1.0
        assert np.linalg.norm(stack.J[:6, 5:]) > 0.0  # the end effector does depend on them


def test_target_errors_and_stopping_rule_with_tolerances() -> None:
    """Per-target errors are the norms of the error blocks; the rule looks only at its levels."""
    base = paper_problems()[0]
    stack = TaskStack(base)
    q = np.random.default_rng(11).uniform(-1, 1, base.robot.nq)
    stack.update(q)
    position, orientation = stack.target_errors()
    np.testing.assert_allclose(
        position, [np.linalg.norm(stack.e[0:3]), np.linalg.norm(stack.e[6:9])]
    )
    np.testing.assert_allclose(orientation, [np.linalg.norm(stack.e[3:6]), 0.0])
    energy = stack.level_energy()
    tol_deg = float(np.degrees(orientation[0]))

    def met(**rule: object) -> bool:
        problem = dataclasses.replace(base, stopping=StoppingRule(energy_tol=None, **rule))
        other = TaskStack(problem)
        other.update(q)
        return other.stopping_met(energy)

    assert met(position_tol=position[0] * 1.001, levels=(0,))
    assert not met(position_tol=position[0] * 0.999, levels=(0,))
    assert met(orientation_tol_deg=tol_deg * 1.001, levels=(0,))
    assert not met(orientation_tol_deg=tol_deg * 0.999, levels=(0,))
    assert met(position_tol=max(position) * 1.001, levels=(0, 1))
    assert min(position) * 1.001 < max(position)  # the two targets' errors differ here
    assert not met(position_tol=min(position) * 1.001, levels=(0, 1))


@pytest.mark.parametrize("suite", ["paper", "multilevel", "whole-body"])
def test_set_query_writes_what_the_per_target_writes_write(suite: str) -> None:
    """The one indexed write of a problem's query values gives the stack's buffers exactly
    what writing each target's pose and springs and the tolerances one by one gives, on
    problems with full-pose and position-only targets and several levels."""
    problems = paper_problems() if suite == "paper" else build_suite(suite, 2)
    first: dict = {}
    pairs = [(first.setdefault(p.structure, p), p) for p in problems]
    pairs = [(p, o) for p, o in pairs if p is not o]
    assert pairs, "no two problems of one structure"
    for problem, other in pairs:
        indexed, by_target = TaskStack(problem), TaskStack(problem)
        indexed.set_query(other)
        targets = other.targets
        by_target.set_targets(
            [t.position for t in targets],
            [t.rotation for t in targets],
            [t.kf for t in targets],
            [t.km for t in targets],
        )
        rule = other.stopping
        by_target.set_tolerances(rule.energy_tol, rule.position_tol, rule.orientation_tol_rad)
        assert np.array_equal(indexed.floats, by_target.floats, equal_nan=True)
        assert not np.array_equal(indexed.floats, TaskStack(problem).floats, equal_nan=True)
