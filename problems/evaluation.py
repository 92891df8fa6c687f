"""The common evaluator: one verdict on a final configuration, whoever computed it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ikbench.problems.kinematics import TaskStack
from ikbench.problems.problem import Problem

LIMIT_TOLERANCE = 1e-6  # rad or length unit: a configuration further outside is not a solution


@dataclass(frozen=True)
class Evaluation:
    """Errors of a configuration, measured afresh with Pinocchio.

    Attributes:
        finite: Whether q is finite (if not, every error is NaN).
        converged: Whether the problem's stopping rule holds at q and q is within the joint
            limits (up to :data:`LIMIT_TOLERANCE`; a wrapping joint's angle is taken modulo
            2 pi into its range first): a configuration outside the limits solves nothing,
            whichever method returned it.
        level_energy: Unscaled spring energy of each level (Eq. 20), energy unit.
        target_position_error: Position error norm per target, robot length unit.
        target_orientation_error_deg: Orientation error angle per target, degrees
            (0 for position-only targets).
        limit_violation: Largest excursion beyond a joint limit, rad or length unit (0 if
            inside the limits or unlimited; wrapping joints modulo 2 pi).
        q_distance: ||q - q0||_2 in the tangent space (``pin.difference``), rad.
        target_position_axis_error: Largest position error component per target (world
            x, y, z), robot length unit.
        target_orientation_axis_error_rad: Largest component of the angle-axis orientation
            error per target, rad (0 for position-only targets).
    """

    finite: bool
    converged: bool
    level_energy: np.ndarray
    target_position_error: np.ndarray
    target_orientation_error_deg: np.ndarray
    limit_violation: float
    q_distance: float
    target_position_axis_error: np.ndarray
    target_orientation_axis_error_rad: np.ndarray

    def level_max(self, errors: np.ndarray, target_level: np.ndarray, level: int) -> float:
        """Largest of ``errors`` over the targets of ``level``."""
        values = errors[target_level == level]
        return float(values.max()) if values.size else math.nan


def evaluate(problem: Problem, q: np.ndarray) -> Evaluation:
    """Evaluate configuration ``q`` against ``problem`` (fresh Pinocchio data)."""
    q = np.asarray(q, dtype=float)
    n_targets = len(problem.targets)
    if q.shape != (problem.robot.nq,) or not np.all(np.isfinite(q)):
        nan_levels = np.full(problem.n_levels, np.nan)
        nan = np.full(n_targets, np.nan)
        return Evaluation(False, False, nan_levels, nan, nan, math.nan, math.nan, nan, nan)
    stack = TaskStack(problem)
    stack.update(q)
    level_energy = stack.level_energy()
    position, orientation_rad = stack.target_errors()
    converged = stack.stopping_met(level_energy)
    robot = problem.robot
    violation = limit_violation(problem, q)
    return Evaluation(
        finite=True,
        converged=bool(converged) and violation <= LIMIT_TOLERANCE,
        level_energy=level_energy,
        target_position_error=position,
        target_orientation_error_deg=np.degrees(orientation_rad),
        limit_violation=violation,
        q_distance=float(np.linalg.norm(robot.difference(problem.q0, q))),
        target_position_axis_error=np.array(
            [np.abs(stack.e[s : s + 3]).max() for s in stack.row_start]
        ),
        target_orientation_axis_error_rad=np.array(
            [np.abs(stack.e[s + 3 : s + t.n_rows]).max(initial=0.0) for s, t in stack.rows()]
        ),
    )


def limit_violation(problem: Problem, q: np.ndarray) -> float:
    """Largest excursion of q beyond a joint limit (rad or length unit); the angle of a
    joint that wraps is first taken modulo 2 pi into its range (the same posture)."""
    robot = problem.robot
    q = q.copy()
    bounds = robot.bounds
    wrap = bounds.q_index[bounds.wrap]
    lower = bounds.lower[bounds.wrap]
    q[wrap] = lower + np.mod(q[wrap] - lower, 2 * math.pi)
    excess = np.maximum(robot.lower_limits - q, q - robot.upper_limits)
    return float(max(0.0, np.max(excess, initial=0.0)))
