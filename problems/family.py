"""How a problem family turns into problems: the :class:`Family` base class of
:mod:`ikbench.problems.families`, layouts of targets, and seeded draws.

Every target comes from Pinocchio forward kinematics of a random configuration
(:func:`ikbench.problems.sampling.random_configuration`).

Problem ``k`` of robot ``r`` in family ``f`` uses its own generator
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(crc32(f), crc32(r), k)))``, so it
does not depend on ``count``, on the other robots or on global state. Generated numbers are
rounded to 12 decimals so that last-bit differences of forward kinematics between platforms
do not change the problems.

A family's layout is a tuple of :class:`TaskSpec`. ``source`` says which random
configuration a target is taken from: ``"a"`` for the configuration that makes the high
levels satisfiable, ``"b"`` for an independent one (a conflicting target). ``far_from``
names a higher-priority target frame the target must provably be incompatible with (see
:mod:`ikbench.problems.bounds`), and ``beyond_reach`` pushes the target position outside
the frame's reach. Design rule for jointly satisfiable levels: the position/orientation
constraints drawn from configuration ``"a"`` never outnumber the joints, so their solution
set is a manifold that a local method can find from any start, not an isolated point.

Problems are spread over the family's robots round robin: problem i goes to robot
``robots[i % len(robots)]``, with id ``family/robot/kkk``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin

from ikbench.problems.arithmetic import norm3
from ikbench.problems.bounds import frame_distance_bound, frame_reach_bound
from ikbench.problems.catalog import ROBOTS, CatalogRobot, get_robot
from ikbench.problems.problem import Problem
from ikbench.problems.robot import Robot
from ikbench.problems.sampling import frame_poses, mid_configuration, random_configuration
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.target import Target

DEFAULT_SEED = 0
ROUND_DECIMALS = 12
CONFLICT_MARGIN = 0.05  # certified conflicts exceed the distance bound by 5 % of the reach
BEYOND_REACH = (1.1, 1.3)  # unreachable targets at 1.1-1.3 x the frame's reach bound
MAX_DRAWS = 2000  # rejection-sampling cap for certified conflicts
StartChoice = Literal["random", "singular", "neutral", "mid"]  # how a family picks q0


@dataclass(frozen=True)
class TaskSpec:
    """One target of a layout.

    Attributes:
        frame: Robot frame.
        level: Priority level (0 = highest).
        pose: Full pose (position + orientation) if True, position only if False.
        source: Configuration the target is taken from, ``"a"`` or ``"b"``.
        far_from: For ``source="b"``: frame of a higher-level target this one must be
            provably incompatible with (distance certificate), or None.
        beyond_reach: Put the position beyond the frame's reach bound (unreachable).
    """

    frame: str
    level: int
    pose: bool
    source: Literal["a", "b"] = "a"
    far_from: str | None = None
    beyond_reach: bool = False


def problem_rng(family: str, robot: str, index: int, seed: int) -> np.random.Generator:
    """The random generator of problem ``index`` of ``robot`` in ``family``."""
    key = (zlib.crc32(family.encode()), zlib.crc32(robot.encode()), index)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def _round(values: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(values, dtype=float), ROUND_DECIMALS) + 0.0  # no -0.0


def _is_certified(robot: Robot, layout: Sequence[TaskSpec], a: dict, b: dict) -> bool:
    """Whether every ``far_from`` target of ``b`` is provably incompatible with ``a``."""
    margin = CONFLICT_MARGIN * robot.reach
    for spec in layout:
        if spec.far_from is None:
            continue
        bound = frame_distance_bound(robot.model, spec.frame, spec.far_from)
        distance = norm3(b[spec.frame].translation - a[spec.far_from].translation)
        if not distance > bound + margin:
            return False
    return True


Draw = Callable[[Robot, np.random.Generator], np.ndarray]


def draw_configurations(
    robot: Robot,
    layout: Sequence[TaskSpec],
    rng: np.random.Generator,
    draw: Draw = random_configuration,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Configurations ``a`` and (if the layout uses it) ``b``, rad, drawn by ``draw``.

    With ``b`` targets, both are redrawn until the conflict certificate holds (at most
    MAX_DRAWS pairs).
    """
    if not any(spec.source == "b" for spec in layout):
        return draw(robot, rng), None
    for _ in range(MAX_DRAWS):
        qa, qb = draw(robot, rng), draw(robot, rng)
        if _is_certified(robot, layout, frame_poses(robot, qa), frame_poses(robot, qb)):
            return qa, qb
    raise RuntimeError(f"{robot.name}: no certified conflict in {MAX_DRAWS} draws")


def _beyond_reach(robot: Robot, frame: str, pose: pin.SE3, rng: np.random.Generator) -> np.ndarray:
    """A position along ``pose``'s direction from the origin, 1.1-1.3x the reach bound."""
    direction = pose.translation / norm3(pose.translation)
    return direction * frame_reach_bound(robot.model, frame) * rng.uniform(*BEYOND_REACH)


def layout_targets(
    robot: Robot,
    layout: Sequence[TaskSpec],
    rng: np.random.Generator,
    draw: Draw = random_configuration,
) -> tuple[Target, ...]:
    """Targets of ``layout``: Eq. 36 springs for full poses, Eq. 37 for positions."""
    rules = spring_rules(robot.reach)
    qa, qb = draw_configurations(robot, layout, rng, draw)
    a = frame_poses(robot, qa)
    b = frame_poses(robot, qb) if qb is not None else {}
    targets = []
    for spec in layout:
        pose = (a if spec.source == "a" else b)[spec.frame]
        position = (
            _beyond_reach(robot, spec.frame, pose, rng) if spec.beyond_reach else pose.translation
        )
        targets.append(
            Target(
                frame=spec.frame,
                position=_round(position),
                rotation=_round(pose.rotation) if spec.pose else None,
                kf=rules.kf,
                km=rules.km if spec.pose else 0.0,
                level=spec.level,
                name=f"{spec.frame}@l{spec.level}{'/b' if spec.source == 'b' else ''}",
            )
        )
    return tuple(targets)


def known_optimum(layout: Sequence[TaskSpec]) -> tuple[float | None, ...]:
    """Best attainable energy per level known by construction: 0 for every level l such that
    all targets of levels 0..l come from configuration ``a`` (satisfiable together), else
    None (left to the reference solver)."""
    n_levels = 1 + max(spec.level for spec in layout)
    known: list[float | None] = []
    for level in range(n_levels):
        upto = [spec for spec in layout if spec.level <= level]
        exact = all(spec.source == "a" and not spec.beyond_reach for spec in upto)
        known.append(0.0 if exact else None)
    return tuple(known)


class Family:
    """A seeded problem family: name, description, the robots it applies to, and problem i
    of a robot from a seed (like qpbenchmark's ``TestSet``).

    Subclasses set the class attributes and implement :meth:`layout`.

    Attributes:
        name: Family name (also the suite name).
        description: One line for listings.
        q0: ``"random"`` (an independent random configuration), ``"singular"`` (the
            robot's :attr:`CatalogRobot.singular_q0_rad`), ``"neutral"``, or ``"mid"`` (the
            middle of the range of every joint, 0 for unlimited joints: TRAC-IK's seed).
        tolerance: ``"ikbench"`` (0.1 mm, 0.01 deg) or ``"tracik"`` (TRAC-IK's 1e-5 m and
            rad) on the targets of the rule's levels.
        rule_levels: Levels the stopping rule applies to; ``None`` means all levels.
        max_iter: Cap on configuration updates.
        tags: Tags added to every problem.
        counts: Problems per robot in each run size (``quick``, ``standard``, ``full``).
    """

    name: ClassVar[str]
    description: ClassVar[str]
    q0: ClassVar[StartChoice] = "random"
    tolerance: ClassVar[Literal["ikbench", "tracik"]] = "ikbench"
    rule_levels: ClassVar[tuple[int, ...] | None] = None
    max_iter: ClassVar[int] = 500
    tags: ClassVar[tuple[str, ...]] = ()
    counts: ClassVar[dict[str, int]] = {"quick": 4, "standard": 25, "full": 200}

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        """The targets this family puts on ``robot`` (frames named by ``entry.roles``)."""
        raise NotImplementedError

    def applies_to(self, entry: CatalogRobot) -> bool:
        """Whether the family puts problems on this robot (default: every fixed-base one)."""
        return not entry.floating_base

    def draw(self, entry: CatalogRobot) -> Draw:
        """How the configurations the targets come from are drawn (default: uniformly)."""
        return random_configuration

    @property
    def robots(self) -> tuple[str, ...]:
        """The built-in robots the family applies to, in catalog order."""
        return tuple(name for name, entry in ROBOTS.items() if self.applies_to(entry))

    def witness(self, robot_name: str, index: int, seed: int) -> np.ndarray:
        """Configuration ``a`` of problem ``index``: its ``source="a"`` targets are its FK."""
        rng = problem_rng(self.name, robot_name, index, seed)
        robot = get_robot(robot_name)
        entry = ROBOTS[robot_name]
        return draw_configurations(robot, self.layout(entry, robot), rng, self.draw(entry))[0]

    def problem(self, robot_name: str, index: int, seed: int) -> Problem:
        """Problem ``index`` of ``robot_name`` from ``seed``."""
        robot, entry = get_robot(robot_name), ROBOTS[robot_name]
        rng = problem_rng(self.name, robot_name, index, seed)
        layout = self.layout(entry, robot)
        targets = layout_targets(robot, layout, rng, self.draw(entry))
        n_levels = 1 + max(t.level for t in targets)
        if self.q0 == "random":
            q0 = random_configuration(robot, rng)
        elif self.q0 == "mid":
            q0 = mid_configuration(robot)
        elif self.q0 == "neutral":
            q0 = pin.neutral(robot.model)
        else:
            q0 = np.array(entry.singular_q0_rad, dtype=float)
        levels = self.rule_levels or range(n_levels)
        rule = StoppingRule.tracik if self.tolerance == "tracik" else StoppingRule.tolerances
        return Problem(
            id=f"{self.name}/{robot_name}/{index:03d}",
            robot=robot,
            targets=targets,
            q0=_round(q0),
            stopping=rule(robot.mm_per_unit, levels),
            max_iter=self.max_iter,
            damping=spring_rules(robot.reach).delta,
            family=self.name,
            tags=(self.name, robot_name, *self.tags),
            seed=seed,
            reference_level_energy=known_optimum(layout),
            description=f"{self.name} on {robot_name} ({robot.length_unit}), seed {seed}, #{index}",
        )

    def generate(
        self, count: int, seed: int | None = None, robots: Sequence[str] | None = None
    ) -> list[Problem]:
        """``count`` problems spread round robin over ``robots`` (default: :attr:`robots`;
        robots the family does not apply to are left out)."""
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        seed = DEFAULT_SEED if seed is None else seed
        robots = tuple(r for r in robots or self.robots if r in self.robots)
        if not robots:
            return []
        return [self.problem(robots[i % len(robots)], i // len(robots), seed) for i in range(count)]
