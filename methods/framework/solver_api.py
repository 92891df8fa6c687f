"""The public solver API: a method prepared once for a robot's target frames, then called in
the user's own loop with target poses and q0 (:func:`prepare`, :class:`Solver`).

Example (positions in the robot's length unit, rotations 3 x 3)::

    solver = ikbench.prepare("spring_zeta", "panda", frames=["panda_hand"])
    result = solver.solve([(position, rotation)], q0)
    results = solver.solve_many([([(position, rotation)], q0), ...], workers=2)

A compiled method answers through its :class:`~ikbench.methods.framework.compiled.CompiledSolver`
without building a :class:`~ikbench.problems.Problem` per call; any other method gets a
validated problem per call (the same answer ``method.solve(problem)`` gives).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.methods.framework.batch import BatchPool, solve_many
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.compiled import CompiledSolver
from ikbench.methods.framework.prepared import prepare_solver
from ikbench.methods.framework.registry import get_method_class, parse_method_spec
from ikbench.problems import Problem, Result, Robot, StoppingRule, Target, get_robot, spring_rules
from ikbench.problems.exceptions import IkBenchError, ProblemDefinitionError
from ikbench.problems.sampling import mid_configuration
from ikbench.problems.target import all_finite, rotation_fault

# A target of a query: a position (3,), or (position, rotation 3 x 3 or None).
TargetPose = Any
# A query of :meth:`Solver.solve_many`: (targets, q0).
Query = tuple[Sequence[TargetPose], Any]
# A query checked (:meth:`Solver._checked`): positions, rotations, q0, cap.
CheckedQuery = tuple[list, list, np.ndarray, int]


class MethodNotApplicableError(IkBenchError, ValueError):
    """The method cannot take the prepared structure (outside its declared capabilities:
    the harness's ``not_applicable``)."""


class Solver:
    """A method prepared for one robot, its target frames, levels and stopping rule.

    Attributes:
        problem: The problem the solver was prepared from (its structure; target poses at
            the origin, q0 the neutral configuration, or the middle of every joint's range
            where the neutral one is outside the limits).
        prepared: The method's prepared solver (``solve(problem)`` of the harness).
    """

    def __init__(self, problem: Problem, prepared: Any) -> None:
        self.problem = problem
        self.prepared = prepared
        self._oriented = [t.rotation is not None for t in problem.targets]
        self._kf = [t.kf for t in problem.targets]
        self._km = [t.km for t in problem.targets]
        self._nq = problem.robot.nq
        self._vector_space = problem.robot.is_vector_space

    @property
    def split(self) -> str:
        """``prepared`` (set up once) or ``per-solve`` (the method's whole solve per call)."""
        return str(getattr(self.prepared, "split", ""))

    def solve(self, targets: Sequence[TargetPose], q0: Any, max_iter: int | None = None) -> Result:
        """Solve for the desired poses ``targets`` (one per prepared frame, in order) from q0.

        Args:
            targets: Per frame a position (3,), length unit, or a pair (position, rotation);
                a frame prepared with orientation needs its rotation (3 x 3, orthonormal).
            q0: Initial configuration, shape (robot.nq,), rad.
            max_iter: Cap on updates (an int >= 0); default: the prepared one.

        Raises:
            ProblemDefinitionError: a field is wrong (named in the text): a wrong number of
                poses, a shape, a value that is not finite, a rotation that is not a rotation
                matrix, a q0 off the manifold, a cap that is not an int >= 0.
        """
        return self._answer(self._checked(targets, q0, max_iter))

    def _checked(
        self, targets: Sequence[TargetPose], q0: Any, max_iter: int | None
    ) -> CheckedQuery:
        """The query as the prepared solver takes it, every field checked."""
        positions, rotations = self._poses(targets)
        q = _numeric(q0, "q0")
        if q.shape != (self._nq,):
            raise ProblemDefinitionError("q0", f"must have {self._nq} entries, got shape {q.shape}")
        if not all_finite(q.tolist()):
            raise ProblemDefinitionError("q0", f"must be finite, got {q}")
        if not self._vector_space and not self.problem.robot.is_configuration(q):
            raise ProblemDefinitionError(
                "q0", "must be a configuration (each (cos, sin) pair and quaternion of unit norm)"
            )
        if fault := self.problem.robot.limit_fault(q):
            raise ProblemDefinitionError("q0", fault)
        cap = self.problem.max_iter if max_iter is None else _checked_cap(max_iter)
        return positions, rotations, q, cap

    def _answer(self, query: CheckedQuery) -> Result:
        """The prepared solver's answer to a checked query."""
        positions, rotations, q, cap = query
        if isinstance(self.prepared, CompiledSolver):
            return self.prepared.solve_targets(
                positions, rotations, self._kf, self._km, q, cap, self.problem.damping
            )
        problem = self._problem(positions, rotations, q, cap)
        begin = getattr(self.prepared, "begin", None)
        if callable(begin):  # a per-solve method's own set-up (PerSolve.begin)
            begin(problem)
        return self.prepared.solve(problem)

    def solve_many(self, queries: Sequence[Query], workers: int = 1) -> list[Result]:
        """The results of many queries ``(targets, q0)`` (as :meth:`solve` takes them), in
        order, bit-identical to calling :meth:`solve` on each: on ``workers`` processes forked
        for this call (1: the loop here). Every query is checked before any is solved, so a
        bad one costs no answer. To answer batch after batch without forking each time, keep
        a :meth:`pool` open.

        Raises:
            ProblemDefinitionError: a query is wrong, named ``queries[k] <field>``.
        """
        return solve_many(self._answer, self._checked_queries(queries), workers)

    def pool(self, workers: int = 2) -> BatchPool:
        """Worker processes forked now, each with this prepared solver: ``pool.solve_many(
        queries)`` answers queries ``(targets, q0)``, every one checked before any is solved,
        as :meth:`solve_many` does; close it (or use ``with``) when done."""
        return BatchPool(self._answer, workers, check=self._checked_queries)

    def _checked_queries(self, queries: Sequence[Query]) -> list[CheckedQuery]:
        """Every query ``(targets, q0)`` checked, in order (checked once, here).

        Raises:
            ProblemDefinitionError: a query is wrong, named ``queries[k] <field>``.
        """
        checked = []
        for k, query in enumerate(queries):
            try:
                targets, q0 = query
            except (TypeError, ValueError):
                raise ProblemDefinitionError(
                    f"queries[{k}]", f"must be a pair (targets, q0), got {query!r:.80}"
                ) from None
            try:
                checked.append(self._checked(targets, q0, None))
            except ProblemDefinitionError as exc:
                raise ProblemDefinitionError(f"queries[{k}] {exc.field}", exc.message) from None
        return checked

    def _poses(self, targets: Sequence[TargetPose]) -> tuple[list, list]:
        if isinstance(targets, str | bytes | Mapping) or not hasattr(targets, "__len__"):
            raise ProblemDefinitionError(
                "targets",
                f"must be a list of poses (one per frame, in the order of the frames "
                f"{[t.frame for t in self.problem.targets]}), got {type(targets).__name__}",
            )
        if len(targets) != len(self._oriented):
            raise ProblemDefinitionError(
                "targets", f"needs {len(self._oriented)} poses (one per frame), got {len(targets)}"
            )
        positions, rotations = [], []
        for i, (pose, oriented) in enumerate(zip(targets, self._oriented, strict=True)):
            position, rotation = _pose_parts(pose, i)
            position = _numeric(position, f"targets[{i}] position")
            if position.shape != (3,):
                raise ProblemDefinitionError(
                    f"targets[{i}] position", f"must have 3 components, got {position.shape}"
                )
            if not all_finite(position.tolist()):
                raise ProblemDefinitionError(
                    f"targets[{i}] position", f"must be finite, got {position}"
                )
            if oriented:
                if rotation is None:
                    raise ProblemDefinitionError(f"targets[{i}] rotation", "is required")
                rotation = _numeric(rotation, f"targets[{i}] rotation")
                if rotation.shape != (3, 3):
                    raise ProblemDefinitionError(
                        f"targets[{i}] rotation", f"must be 3x3, got shape {rotation.shape}"
                    )
                fault = rotation_fault(rotation)
                if fault:
                    raise ProblemDefinitionError(f"targets[{i}] rotation", fault)
            positions.append(position)
            rotations.append(rotation if oriented else None)
        return positions, rotations

    def _problem(self, positions: list, rotations: list, q0: np.ndarray, cap: int) -> Problem:
        """A validated problem of the query, for a method without a compiled solver."""
        targets = tuple(
            dataclasses.replace(t, position=p, rotation=r)
            for t, p, r in zip(self.problem.targets, positions, rotations, strict=True)
        )
        return dataclasses.replace(self.problem, targets=targets, q0=q0, max_iter=cap)


def _pose_parts(pose: Any, i: int) -> tuple[Any, Any]:
    """(position, rotation or None) of the pose of ``targets[i]``: a tuple or list of two
    items is a pair (position, rotation); anything else a position (three numbers).

    Raises:
        ProblemDefinitionError: a :class:`Target` (whose springs would be dropped: the
            solver's are set when it is prepared), naming what to give instead.
    """
    if isinstance(pose, Target):
        raise ProblemDefinitionError(
            f"targets[{i}]",
            "is a Target; give its pose, (target.position, target.rotation) "
            "(the springs are the solver's, set by ikbench.prepare)",
        )
    if isinstance(pose, tuple | list) and len(pose) == 2:
        return pose[0], pose[1]
    return pose, None


def _numeric(values: Any, field: str) -> np.ndarray:
    """``values`` as a float array.

    Raises:
        ProblemDefinitionError: they are not numbers, naming ``field``.
    """
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemDefinitionError(field, f"must be numeric: {exc}") from None


def _checked_cap(max_iter: Any) -> int:
    """``max_iter`` if it is an int >= 0 (a negative cap would never stop the compiled loop).

    Raises:
        ProblemDefinitionError: it is not.
    """
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ProblemDefinitionError("max_iter", f"must be an int >= 0, got {max_iter!r}")
    return int(max_iter)


def _per_frame(name: str, values: Any, default: Any, frames: list[str]) -> list[Any]:
    """``values`` (one per frame; None: ``default`` for each) as a list, or the
    :class:`ProblemDefinitionError` naming ``name``: a text or a mapping is not a list."""
    if values is None:
        return [default] * len(frames)
    if isinstance(values, str | bytes | Mapping) or not hasattr(values, "__len__"):
        message = f"must be a list with one entry per frame, got {values!r}"
        raise ProblemDefinitionError(name, message)
    values = list(values)
    if len(values) != len(frames):
        message = f"needs one entry per frame ({len(frames)}), got {len(values)}"
        raise ProblemDefinitionError(name, message)
    return values


def prepare(
    method: str,
    robot: Robot | str,
    frames: Sequence[str],
    levels: Sequence[int] | None = None,
    position_only: Sequence[bool] | None = None,
    *,
    stopping: StoppingRule | None = None,
    max_iter: int = 1000,
    damping: float | None = None,
    traces: bool = False,
) -> Solver:
    """A method prepared for targets on ``frames`` of ``robot``, to call in a loop.

    Args:
        method: A method spec, e.g. ``"spring_zeta"`` or ``"multiplier:alpha=0.4"``.
        robot: A :class:`Robot` or the name of a catalogue robot (``get_robot``).
        frames: The target frames, in the order :meth:`Solver.solve` takes their poses.
        levels: Priority level of each frame (0 = highest; default: all 0).
        position_only: Per frame, whether only its position is a target (default: none).
        stopping: The stopping rule; default: a :class:`Problem`'s (0.1 mm and 0.01 deg on
            every level).
        max_iter: Cap on updates per call (default 1000, as a :class:`Problem`).
        damping: delta of Eq. 26 (energy unit); default: Eq. 38 for the robot's reach.
        traces: Whether results keep the per-iteration level energies.

    Springs follow Eq. 36-37 for the robot's reach (K_f = 1; K_m = K_f L^2 / pi for a full
    pose, 0 for a position-only target), as the generated problem families use.

    Raises:
        ProblemDefinitionError: a field is wrong (a robot that is not one, frames given as
            one string, an unknown frame, lengths that differ).
        MethodNotApplicableError: the method cannot take these targets on this robot (as
            the harness's ``not_applicable``: e.g. a single-frame solver given two frames).
        KeyError or ValueError: an unknown method or robot, or a bad parameter.
    """
    robot = get_robot(robot) if isinstance(robot, str) else robot
    if not isinstance(robot, Robot):
        raise ProblemDefinitionError(
            "robot", f"must be a Robot or a catalogue robot's name, got {type(robot).__name__}"
        )
    if isinstance(frames, str):
        raise ProblemDefinitionError("frames", f"must be a list of frame names, got {frames!r}")
    frames = list(frames)
    levels = _per_frame("levels", levels, 0, frames)
    position_only = _per_frame("position_only", position_only, False, frames)
    for i, level in enumerate(levels):
        if isinstance(level, bool) or not isinstance(level, int | np.integer) or level < 0:
            message = f"must be an integer >= 0 (0 = highest), got {level!r}"
            raise ProblemDefinitionError(f"levels[{i}]", message)
    for i, only in enumerate(position_only):
        if not isinstance(only, bool | np.bool_):
            raise ProblemDefinitionError(f"position_only[{i}]", f"must be a bool, got {only!r}")
    rules = spring_rules(robot.reach)
    targets = tuple(
        Target(
            frame=frame,
            position=np.zeros(3),
            rotation=None if only else np.eye(3),
            kf=rules.kf,
            km=0.0 if only else rules.km,
            level=int(level),  # an integer (checked above): numpy's as Python's
        )
        for frame, level, only in zip(frames, levels, position_only, strict=True)
    )
    q0 = np.asarray(pin.neutral(robot.model), dtype=float)
    if robot.limit_fault(q0):  # a URDF's zero outside a joint's range (iCub's elbows)
        q0 = mid_configuration(robot)
    problem = Problem(
        id=f"prepared/{robot.name}",
        robot=robot,
        targets=targets,
        q0=q0,
        stopping=stopping,  # type: ignore[arg-type]  # None: the Problem's default
        max_iter=max_iter,
        damping=damping,  # type: ignore[arg-type]  # None: Eq. 38
    )
    variant = parse_method_spec(method)
    if refusal := capabilities_of(get_method_class(variant.name)).refusal(problem):
        raise MethodNotApplicableError(f"method {method!r} on robot {robot.name!r} {refusal}")
    return Solver(problem, prepare_solver(variant.create(), problem, traces=traces))
