"""The problem every method solves: robot, prioritized targets, q0 and stopping rule."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ikbench.problems.exceptions import ProblemDefinitionError
from ikbench.problems.robot import Robot
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.target import Target


@dataclass(frozen=True, eq=False)
class Problem:
    """One prioritized IK problem. Validated on construction; immutable afterwards.

    Attributes:
        id: Unique identifier, ``family/name``, e.g. ``paper/test1``.
        robot: The robot.
        targets: Targets, any number, on contiguous priority levels 0..n_levels-1.
        q0: Initial configuration, shape (robot.nq,), rad (or length unit for prisms; a
            continuous joint's (cos, sin), a free flyer's position and quaternion).
        stopping: Convergence rule shared by all methods and the evaluator; default: every
            target of every level within 0.1 mm and 0.01 deg, in the robot's length unit
            (:meth:`StoppingRule.tolerances`).
        max_iter: Cap on configuration updates.
        damping: The problem-scaled damping constant delta of Eq. 26 / Eq. 38, in the
            problem's energy unit; spring-type methods use it unless told otherwise.
            Default: Eq. 38 for the robot's reach (:func:`spring_rules`).
        family: Problem family, e.g. ``paper``.
        tags: Free labels (``singular``, ``unreachable`` ...).
        seed: Seed of the generator that made this problem, if any.
        reference_level_energy: Best attainable energy of each level, where known (e.g.
            derived analytically); ``None`` entries where unknown.
        description: One line for reports.
    """

    id: str
    robot: Robot
    targets: tuple[Target, ...]
    q0: np.ndarray
    # None (the default) is resolved in __post_init__: a constructed Problem always has both.
    stopping: StoppingRule = None  # type: ignore[assignment]
    max_iter: int = 1000
    damping: float = None  # type: ignore[assignment]
    family: str = ""
    tags: tuple[str, ...] = ()
    seed: int | None = None
    reference_level_energy: tuple[float | None, ...] | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ProblemDefinitionError("id", "must be a non-empty string")
        where = f"problem {self.id!r}"
        if not isinstance(self.robot, Robot):
            raise ProblemDefinitionError(f"{where}: robot", "must be an ikbench.problems.Robot")
        targets = tuple(self.targets)
        if not targets:
            raise ProblemDefinitionError(f"{where}: targets", "at least one target is required")
        for i, target in enumerate(targets):
            if not isinstance(target, Target):
                raise ProblemDefinitionError(
                    f"{where}: targets[{i}]", "must be an ikbench.problems.Target"
                )
            self.robot.frame_id(target.frame, f"{where}: targets[{i}].frame")
        levels = sorted({t.level for t in targets})
        if levels != list(range(len(levels))):
            raise ProblemDefinitionError(
                f"{where}: targets[].level", f"levels must be contiguous from 0, got {levels}"
            )
        object.__setattr__(self, "targets", targets)
        q0 = np.asarray(self.q0, dtype=float)
        if q0.shape != (self.robot.nq,):
            raise ProblemDefinitionError(
                f"{where}: q0", f"must have {self.robot.nq} entries, got shape {q0.shape}"
            )
        if not np.all(np.isfinite(q0)):
            raise ProblemDefinitionError(f"{where}: q0", "must be finite")
        if not self.robot.is_configuration(q0, 1e-9):
            raise ProblemDefinitionError(
                f"{where}: q0",
                "is not a configuration of the robot: the (cos, sin) pair of a continuous joint "
                "and the quaternion of a free flyer must have unit norm",
            )
        if fault := self.robot.limit_fault(q0):
            raise ProblemDefinitionError(f"{where}: q0", fault)
        q0 = q0.copy()
        q0.setflags(write=False)
        object.__setattr__(self, "q0", q0)
        if self.stopping is None:
            rule = StoppingRule.tolerances(self.robot.mm_per_unit, range(len(levels)))
            object.__setattr__(self, "stopping", rule)
        if self.damping is None:
            object.__setattr__(self, "damping", spring_rules(self.robot.reach).delta)
        if not isinstance(self.stopping, StoppingRule):
            raise ProblemDefinitionError(f"{where}: stopping", "must be a StoppingRule")
        if any(level >= len(levels) for level in self.stopping.levels):
            raise ProblemDefinitionError(
                f"{where}: stopping.levels", f"refers to a level beyond {len(levels) - 1}"
            )
        if (
            isinstance(self.max_iter, bool)
            or not isinstance(self.max_iter, int)
            or self.max_iter < 0
        ):
            raise ProblemDefinitionError(
                f"{where}: max_iter", f"must be an int >= 0, got {self.max_iter!r}"
            )
        if not (isinstance(self.damping, int | float) and math.isfinite(self.damping)) or (
            self.damping <= 0
        ):
            raise ProblemDefinitionError(
                f"{where}: damping", f"must be positive, got {self.damping}"
            )
        if self.reference_level_energy is not None and len(self.reference_level_energy) != len(
            levels
        ):
            raise ProblemDefinitionError(
                f"{where}: reference_level_energy", f"needs one entry per level ({len(levels)})"
            )
        object.__setattr__(self, "tags", tuple(self.tags))

    @property
    def n_levels(self) -> int:
        """Number of priority levels."""
        return 1 + max(t.level for t in self.targets)

    @property
    def length_unit(self) -> str:
        """The robot's length unit (``mm`` or ``m``)."""
        return self.robot.length_unit

    def targets_at(self, level: int) -> list[Target]:
        """Targets on ``level``, in problem order."""
        return [t for t in self.targets if t.level == level]

    @cached_property
    def structure(self) -> tuple:
        """What a prepared solver or evaluator may depend on, as a hashable value (computed
        once): the robot as :meth:`content_hash` identifies it (name, source, definition),
        per target its frame, level and whether it has an orientation, the level count, and
        which criteria the stopping rule sets, on which levels. Everything else (positions,
        rotations, springs, q0, the cap, the tolerance values, delta) is a query."""
        robot, rule = self.robot, self.stopping
        return (
            robot.name,
            robot.source,
            robot.definition(),
            tuple((t.frame, t.level, t.has_orientation) for t in self.targets),
            self.n_levels,
            (
                rule.energy_tol is not None,
                rule.position_tol is not None,
                rule.orientation_tol_deg is not None,
                tuple(rule.levels),
            ),
        )

    def content_hash(self) -> str:
        """SHA-256 (first 16 hex digits) of everything that defines the problem numerically
        (computed once: a problem does not change)."""
        return self._content_hash

    @cached_property
    def _content_hash(self) -> str:
        h = hashlib.sha256()
        h.update(self.robot.name.encode())
        h.update(self.robot.source.encode())
        if definition := self.robot.definition():  # only robots built with extras
            h.update(definition.encode())
        h.update(np.asarray(self.q0).tobytes())
        for t in self.targets:
            h.update(t.frame.encode())
            h.update(np.asarray(t.position, dtype=float).tobytes())
            if t.rotation is not None:
                h.update(np.asarray(t.rotation, dtype=float).tobytes())
            h.update(np.array([t.kf, t.km, t.level], dtype=float).tobytes())
        h.update(self.stopping.describe().encode())
        h.update(np.array([self.max_iter, self.damping], dtype=float).tobytes())
        return h.hexdigest()[:16]
