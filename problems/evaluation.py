"""The common evaluator: one verdict on a final configuration, whoever computed it.

The evaluator is prepared once per problem *structure* in each process
(:class:`StructureEvaluator`, kept by :func:`evaluator_for`): its :class:`TaskStack`
(Pinocchio data, packed buffers) and the index arrays of its targets' rows are built once,
and each configuration then costs one Pinocchio pass and a few numpy operations. A
problem's query values (desired poses, springs, tolerance values) are written into the
stack before every evaluation (:meth:`TaskStack.set_query`), so the values are those of a
stack built afresh for the problem, bit for bit (``evaluate(problem, q, prepared=False)``
builds everything for the call).
The evaluator shares nothing with the methods' prepared solvers.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np

from ikbench.problems.compiled import jit
from ikbench.problems.kinematics import TaskStack
from ikbench.problems.problem import Problem
from ikbench.problems.robot import LIMIT_TOLERANCE, Robot
from ikbench.problems.structure_memo import LastStructure

EVALUATORS_PER_ROBOT = 64  # prepared structures kept per robot (least recently used dropped)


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


_new_evaluation = object.__new__


def _evaluation(fields: dict) -> Evaluation:
    """The :class:`Evaluation` of ``fields`` (every field by name), made without the frozen
    dataclass's ``__init__`` (its ``object.__setattr__`` per field costs about 3 us a call
    warm, more in a run, once per evaluation); the same object as ``Evaluation(**fields)``."""
    evaluation = _new_evaluation(Evaluation)
    evaluation.__dict__.update(fields)
    return evaluation


def _not_finite(problem: Problem) -> Evaluation:
    """The evaluation of a q that is not finite or not of the robot's size: NaN errors."""
    nan_levels = np.full(problem.n_levels, np.nan)
    nan = np.full(len(problem.targets), np.nan)
    return Evaluation(False, False, nan_levels, nan, nan, math.nan, math.nan, nan, nan)


class LimitCheck:
    """:func:`limit_violation` of one robot, its limit arrays read once."""

    def __init__(self, robot: Robot) -> None:
        bounds = robot.bounds
        self.wrap = bounds.q_index[bounds.wrap]
        self.wrap_lower = bounds.lower[bounds.wrap]
        self.lower = np.ascontiguousarray(robot.lower_limits, dtype=float)
        self.upper = np.ascontiguousarray(robot.upper_limits, dtype=float)

    def violation(self, q: np.ndarray) -> float:
        """Largest excursion of q beyond a limit (rad or length unit), wrapping joints
        taken modulo 2 pi into their range first."""
        if self.wrap.size:
            q = q.copy()
            lower = self.wrap_lower
            q[self.wrap] = lower + np.mod(q[self.wrap] - lower, 2 * math.pi)
        elif not (q.flags.c_contiguous and q.flags.writeable):  # the kernel's compiled type
            q = q.copy()
        return limit_excess(q, self.lower, self.upper)


@jit
def limit_excess(q, lower, upper):
    """max(0, lower - q, q - upper) over the joints (the same differences as numpy's; one
    compiled call costs less than numpy's few or a Python loop over the joints); never
    -0.0."""
    excess = 0.0
    for i in range(q.size):
        excess = max(excess, lower[i] - q[i], q[i] - upper[i])
    return excess + 0.0


class StructureEvaluator:
    """The common evaluator prepared for one problem structure: robot, target frames,
    levels, which targets are position-only, which of the stopping rule's criteria are set
    and on which levels (:func:`evaluation_structure`).

    Not thread-safe on its own (its stack is shared); :func:`evaluate` serialises calls.
    """

    def __init__(self, problem: Problem) -> None:
        self.stack = TaskStack(problem)
        self.limits = LimitCheck(problem.robot)
        self.lock = threading.Lock()
        self._n_targets = len(problem.targets)

    def evaluate(self, problem: Problem, q: np.ndarray) -> Evaluation:
        """Evaluate finite ``q`` (shape (nq,)) against ``problem``, a problem of this
        structure: one Pinocchio pass and one compiled call on the stack set to the
        problem's query (:meth:`TaskStack.judge`)."""
        stack = self.stack
        stack.set_query(problem)
        converged = stack.judge(q)
        level_energy, position, orientation_rad, axes = stack.judged()
        violation = self.limits.violation(q)
        step = problem.robot.difference(problem.q0, q)
        n = self._n_targets
        return _evaluation(
            {
                "finite": True,
                "converged": converged and violation <= LIMIT_TOLERANCE,
                "level_energy": level_energy,
                "target_position_error": position,
                "target_orientation_error_deg": np.degrees(orientation_rad),
                "limit_violation": violation,
                "q_distance": math.sqrt(step.dot(step)),  # np.linalg.norm's sum, not its cost
                "target_position_axis_error": axes[:n],
                "target_orientation_axis_error_rad": axes[n:],
            }
        )


def evaluation_structure(problem: Problem) -> Hashable:
    """What a :class:`StructureEvaluator` depends on: :attr:`Problem.structure`."""
    return problem.structure


_EVALUATORS: weakref.WeakKeyDictionary[Robot, OrderedDict[Hashable, StructureEvaluator]] = (
    weakref.WeakKeyDictionary()
)
_EVALUATORS_LOCK = threading.Lock()


_LAST: LastStructure[StructureEvaluator] = LastStructure()  # the evaluator last asked for


def evaluator_for(problem: Problem) -> StructureEvaluator:
    """This process's evaluator of ``problem``'s structure, prepared on first use (kept
    while its robot lives, at most :data:`EVALUATORS_PER_ROBOT` per robot). The one last
    asked for is found without the look-up (a group's jobs share their structure)."""
    evaluator = _LAST.get(problem)
    if evaluator is None:
        evaluator = _LAST.keep(problem, _evaluator_of(problem, evaluation_structure(problem)))
    return evaluator


def _evaluator_of(problem: Problem, key: Hashable) -> StructureEvaluator:
    with _EVALUATORS_LOCK:
        prepared = _EVALUATORS.setdefault(problem.robot, OrderedDict())
        evaluator = prepared.get(key)
        if evaluator is not None:
            prepared.move_to_end(key)
            return evaluator
    evaluator = StructureEvaluator(problem)
    with _EVALUATORS_LOCK:
        prepared[key] = evaluator
        if len(prepared) > EVALUATORS_PER_ROBOT:
            prepared.popitem(last=False)
    return evaluator


def evaluate(problem: Problem, q: np.ndarray, *, prepared: bool = True) -> Evaluation:
    """Evaluate configuration ``q`` against ``problem`` with Pinocchio.

    Args:
        problem: The problem (its targets, springs, q0, stopping rule).
        q: Configuration, shape (robot.nq,).
        prepared: Use this process's evaluator of the problem's structure
            (:func:`evaluator_for`); False builds everything for this call
            (:func:`_evaluate_fresh`: the same values, bit for bit, slower).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (problem.robot.nq,) or not all(map(math.isfinite, q.tolist())):
        return _not_finite(problem)
    if not prepared:
        return _evaluate_fresh(problem, q)
    return evaluate_finite(problem, q)


def evaluate_finite(problem: Problem, q: np.ndarray) -> Evaluation:
    """:func:`evaluate` of a ``q`` known to be a finite float array of shape (robot.nq,)
    (the harness has checked its result already): the same evaluation, without checking
    again."""
    evaluator = evaluator_for(problem)
    with evaluator.lock:
        return evaluator.evaluate(problem, q)


def _evaluate_fresh(problem: Problem, q: np.ndarray) -> Evaluation:
    """:meth:`StructureEvaluator.evaluate` the plain way, everything built for this call:
    a fresh TaskStack and limit arrays, target by target (the reference the prepared
    evaluator is tested against)."""
    stack = TaskStack(problem)
    stack.update(q)
    level_energy = stack.level_energy()
    position, orientation_rad = stack.target_errors()
    converged = stack.stopping_met(level_energy)
    violation = limit_violation(problem, q)
    return Evaluation(
        finite=True,
        converged=bool(converged) and violation <= LIMIT_TOLERANCE,
        level_energy=level_energy,
        target_position_error=position,
        target_orientation_error_deg=np.degrees(orientation_rad),
        limit_violation=violation,
        q_distance=float(np.linalg.norm(problem.robot.difference(problem.q0, q))),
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
