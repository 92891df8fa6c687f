"""Appendix 1's angle-axis vector phi(R) against Pinocchio's log3, used by every method."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ikbench.problems import TaskStack, paper_problems

SQRT2_PI_2 = math.sqrt(2.0) * math.pi / 2.0


def phi_appendix1(R: np.ndarray) -> np.ndarray:
    """Eq. A1-A6, written independently of Pinocchio (up to the sign of Eq. A3-A6)."""
    ell = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    norm = np.linalg.norm(ell)
    trace = np.trace(R)
    if norm > 1e-12:
        return math.atan2(norm, trace - 1.0) / norm * ell
    if trace > 0:
        return np.zeros(3)
    root = np.sqrt(np.maximum(np.diag(R) + 1.0, 0.0))
    r21, r32, r13 = R[1, 0], R[2, 1], R[0, 2]
    if r21 >= 0 and r32 >= 0 and r13 >= 0:  # (A3)
        signs = np.array([1.0, 1.0, 1.0])
    elif r21 >= 0 and r32 < 0 and r13 <= 0:  # (A4)
        signs = np.array([1.0, 1.0, -1.0])
    elif r21 < 0 and r32 <= 0 and r13 >= 0:  # (A5)
        signs = np.array([1.0, -1.0, 1.0])
    else:  # (A6)
        signs = np.array([-1.0, 1.0, 1.0])
    return SQRT2_PI_2 * signs * root


def random_rotations(count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [pin.Quaternion(*q / np.linalg.norm(q)).matrix() for q in rng.normal(size=(count, 4))]


def same_up_to_pi_sign(a: np.ndarray, b: np.ndarray, atol: float) -> bool:
    """Equal, or opposite with norm pi (a rotation by pi is the same about +axis and -axis)."""
    return np.allclose(a, b, atol=atol) or (
        np.allclose(a, -b, atol=atol) and abs(np.linalg.norm(a) - math.pi) < 1e-6
    )


@pytest.mark.parametrize("R", random_rotations(200, seed=1))
def test_phi_matches_log3_on_random_rotations(R: np.ndarray) -> None:
    np.testing.assert_allclose(phi_appendix1(R), pin.log3(R), atol=1e-9)


@pytest.mark.parametrize("gap", [1e-3, 1e-6, 1e-9])
@pytest.mark.parametrize("seed", range(5))
def test_phi_matches_log3_near_pi(gap: float, seed: int) -> None:
    axis = np.random.default_rng(seed).normal(size=3)
    axis /= np.linalg.norm(axis)
    R = pin.exp3((math.pi - gap) * axis)
    ours, theirs = phi_appendix1(R), pin.log3(R)
    assert abs(np.linalg.norm(theirs) - (math.pi - gap)) < 1e-6
    # Near pi the A2 formula loses digits (|ell| ~ gap); agreement is to ~ eps / gap.
    assert same_up_to_pi_sign(ours, theirs, atol=max(1e-9, 1e-12 / gap))


@pytest.mark.parametrize(
    "axis",
    [
        [1, 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 1, 1],  # A3: all off-diagonals >= 0
        [1, 1, -1],  # A4
        [1, -1, 1],  # A5
        [-1, 1, 1],  # A6
        [1, 2, 0],
        [0, 1, -3],
    ],
)
def test_symmetric_rotations_by_pi(axis: list[float]) -> None:
    unit = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    R = pin.exp3(math.pi * unit)
    assert np.allclose(R, R.T)  # ||ell|| = 0 and tr R = -1: the symmetric case of Eq. A2
    ours, theirs = phi_appendix1(R), pin.log3(R)
    assert abs(np.linalg.norm(theirs) - math.pi) < 1e-9
    assert same_up_to_pi_sign(ours, theirs, atol=1e-7)
    assert same_up_to_pi_sign(theirs, math.pi * unit, atol=1e-7)


def test_identity_gives_zero() -> None:
    np.testing.assert_array_equal(phi_appendix1(np.eye(3)), np.zeros(3))
    np.testing.assert_allclose(pin.log3(np.eye(3)), np.zeros(3), atol=1e-15)


def test_task_stack_orientation_error_is_phi_of_rd_rt() -> None:
    problem = paper_problems()[0]
    stack = TaskStack(problem)
    q = np.random.default_rng(3).uniform(-1, 1, problem.robot.nq)
    stack.update(q)
    model, data = problem.robot.model, problem.robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    R = data.oMf[model.getFrameId("ee")].rotation
    expected = phi_appendix1(problem.targets[0].rotation @ R.T)  # Eq. 2
    np.testing.assert_allclose(stack.e[3:6], expected, atol=1e-9)
