"""Seeded generators of the problem families: ``(count, seed) -> list[Problem]``.

Every target comes from Pinocchio forward kinematics of a random configuration drawn
uniformly within the joint limits, intersected with [-pi, pi] rad; joints without limits
(paper9) are drawn in [-pi/2, pi/2] rad. Problem ``k`` of robot ``r`` in family ``f`` uses
its own generator ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(crc32(f),
crc32(r), k)))``, so it does not depend on ``count``, on the other robots or on global
state. Generated numbers are rounded to 12 decimals so that last-bit differences of
forward kinematics between platforms do not change the problems.

Problems are spread over the shipped robots round robin: problem i of a family goes to
robot ``SHIPPED_ROBOTS[i % 5]``, with id ``family/robot/kkk``.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from problems.bounds import frame_distance_bound, frame_reach_bound
from problems.layouts import LAYOUTS, SHIPPED_ROBOTS, SINGULAR_Q0_RAD, TaskSpec
from problems.problem import Problem
from problems.robot import Robot
from problems.robots import get_robot
from problems.springs import spring_rules
from problems.stopping import StoppingRule
from problems.target import Target

DEFAULT_SEED = 0
UNLIMITED_HALF_RANGE_RAD = math.pi / 2  # sampling range of joints without limits
SAMPLE_CLIP_RAD = math.pi  # limits wider than +-pi are sampled in +-pi
ROUND_DECIMALS = 12
POSITION_TOL_MM = 0.1  # "converged": every target of the rule's levels within 0.1 mm ...
ORIENTATION_TOL_DEG = 0.01  # ... and 0.01 deg
CONFLICT_MARGIN = 0.05  # certified conflicts exceed the distance bound by 5 % of the reach
BEYOND_REACH = (1.1, 1.3)  # unreachable targets at 1.1-1.3 x the frame's reach bound
MAX_DRAWS = 2000  # rejection-sampling cap for certified conflicts


@dataclass(frozen=True)
class FamilySpec:
    """How one family sets q0, the stopping rule and the iteration cap.

    Attributes:
        name: Family name (also the suite name).
        description: One line for listings.
        q0: ``"random"`` (an independent random configuration) or ``"singular"`` (the
            robot's :data:`problems.layouts.SINGULAR_Q0_RAD`).
        rule_levels: Levels the stopping rule applies to; ``None`` means all levels.
        max_iter: Cap on configuration updates.
        tags: Tags added to every problem.
    """

    name: str
    description: str
    q0: Literal["random", "singular"]
    rule_levels: tuple[int, ...] | None
    max_iter: int
    tags: tuple[str, ...] = ()


FAMILY_SPECS: dict[str, FamilySpec] = {
    spec.name: spec
    for spec in (
        FamilySpec(
            "reachable",
            "all targets from FK of one random configuration; rule on all levels",
            "random",
            None,
            500,
        ),
        FamilySpec(
            "conflict",
            "level 0 reachable, lower level from an independent configuration, conflict "
            "certified by a distance bound; rule on level 0",
            "random",
            (0,),
            500,
            ("conflict",),
        ),
        FamilySpec(
            "unreachable",
            "level-0 position at 1.1-1.3x the frame's reach bound; rule on level 0 is "
            "unattainable by design, compare energy_gap_l0",
            "random",
            (0,),
            300,
            ("unreachable",),
        ),
        FamilySpec(
            "singular-start",
            "reachable targets, q0 a singular configuration (stretched or folded); rule on all "
            "levels",
            "singular",
            None,
            500,
            ("singular",),
        ),
        FamilySpec(
            "multilevel",
            "three levels (Appendix 2), position-only and full-pose targets; levels 0-1 "
            "satisfiable, level 2 certified in conflict; rule on levels 0 and 1",
            "random",
            (0, 1),
            1000,
        ),
    )
}


def problem_rng(family: str, robot: str, index: int, seed: int) -> np.random.Generator:
    """The random generator of problem ``index`` of ``robot`` in ``family``."""
    key = (zlib.crc32(family.encode()), zlib.crc32(robot.encode()), index)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def sampling_bounds(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper sampling bounds of each joint, rad (see module docstring)."""
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -UNLIMITED_HALF_RANGE_RAD)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, UNLIMITED_HALF_RANGE_RAD)
    return np.maximum(lower, -SAMPLE_CLIP_RAD), np.minimum(upper, SAMPLE_CLIP_RAD)


def random_configuration(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration drawn uniformly within :func:`sampling_bounds`, rad."""
    lower, upper = sampling_bounds(robot)
    return lower + (upper - lower) * rng.random(robot.nq)


def singular_configuration(robot_name: str) -> np.ndarray:
    """The singular start of ``robot_name`` (:data:`SINGULAR_Q0_RAD`), rad."""
    return np.array(SINGULAR_Q0_RAD[robot_name], dtype=float)


def frame_poses(robot: Robot, q: np.ndarray) -> dict[str, pin.SE3]:
    """World placement of every frame at ``q`` (Pinocchio FK), keyed by frame name."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {f.name: data.oMf[i].copy() for i, f in enumerate(robot.model.frames)}


def _round(values: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(values, dtype=float), ROUND_DECIMALS) + 0.0  # no -0.0


def _is_certified(robot: Robot, layout: Sequence[TaskSpec], a: dict, b: dict) -> bool:
    """Whether every ``far_from`` target of ``b`` is provably incompatible with ``a``."""
    margin = CONFLICT_MARGIN * robot.reach
    for spec in layout:
        if spec.far_from is None:
            continue
        bound = frame_distance_bound(robot.model, spec.frame, spec.far_from)
        distance = np.linalg.norm(b[spec.frame].translation - a[spec.far_from].translation)
        if not distance > bound + margin:
            return False
    return True


def draw_configurations(
    robot: Robot, layout: Sequence[TaskSpec], rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray | None]:
    """Configurations ``a`` and (if the layout uses it) ``b``, rad.

    With ``b`` targets, both are redrawn until the conflict certificate holds (at most
    MAX_DRAWS pairs).
    """
    if not any(spec.source == "b" for spec in layout):
        return random_configuration(robot, rng), None
    for _ in range(MAX_DRAWS):
        qa, qb = random_configuration(robot, rng), random_configuration(robot, rng)
        if _is_certified(robot, layout, frame_poses(robot, qa), frame_poses(robot, qb)):
            return qa, qb
    raise RuntimeError(f"{robot.name}: no certified conflict in {MAX_DRAWS} draws")


def _beyond_reach(robot: Robot, frame: str, pose: pin.SE3, rng: np.random.Generator) -> np.ndarray:
    """A position along ``pose``'s direction from the origin, 1.1-1.3x the reach bound."""
    direction = pose.translation / np.linalg.norm(pose.translation)
    return direction * frame_reach_bound(robot.model, frame) * rng.uniform(*BEYOND_REACH)


def layout_targets(
    robot: Robot, layout: Sequence[TaskSpec], rng: np.random.Generator
) -> tuple[Target, ...]:
    """Targets of ``layout``: Eq. 36 springs for full poses, Eq. 37 for positions."""
    rules = spring_rules(robot.reach)
    qa, qb = draw_configurations(robot, layout, rng)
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


def stopping_rule(robot: Robot, levels: tuple[int, ...]) -> StoppingRule:
    """0.1 mm (in the robot's unit) and 0.01 deg on every target of ``levels``."""
    return StoppingRule(
        energy_tol=None,
        position_tol=POSITION_TOL_MM / robot.mm_per_unit,
        orientation_tol_deg=ORIENTATION_TOL_DEG,
        levels=levels,
    )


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


def witness_configuration(family: str, robot_name: str, index: int, seed: int) -> np.ndarray:
    """Configuration ``a`` of a generated problem: its ``source="a"`` targets are its FK."""
    rng = problem_rng(family, robot_name, index, seed)
    return draw_configurations(get_robot(robot_name), LAYOUTS[robot_name][family], rng)[0]


def family_problem(family: str, robot_name: str, index: int, seed: int) -> Problem:
    """Problem ``index`` of ``robot_name`` in ``family``."""
    spec = FAMILY_SPECS[family]
    robot = get_robot(robot_name)
    rng = problem_rng(family, robot_name, index, seed)
    layout = LAYOUTS[robot_name][family]
    targets = layout_targets(robot, layout, rng)
    n_levels = 1 + max(t.level for t in targets)
    q0 = (
        random_configuration(robot, rng)
        if spec.q0 == "random"
        else singular_configuration(robot_name)
    )
    return Problem(
        id=f"{family}/{robot_name}/{index:03d}",
        robot=robot,
        targets=targets,
        q0=_round(q0),
        stopping=stopping_rule(robot, spec.rule_levels or tuple(range(n_levels))),
        max_iter=spec.max_iter,
        damping=spring_rules(robot.reach).delta,
        family=family,
        tags=(family, robot_name, *spec.tags),
        seed=seed,
        reference_level_energy=known_optimum(layout),
        description=f"{family} on {robot_name} ({robot.length_unit}), seed {seed}, #{index}",
    )


def generate(
    family: str,
    count: int,
    seed: int | None = None,
    robots: Sequence[str] = SHIPPED_ROBOTS,
) -> list[Problem]:
    """``count`` problems of ``family`` spread round robin over ``robots``."""
    if family not in FAMILY_SPECS:
        raise KeyError(f"unknown family {family!r}; families: {', '.join(FAMILY_SPECS)}")
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    seed = DEFAULT_SEED if seed is None else seed
    return [
        family_problem(family, robots[i % len(robots)], i // len(robots), seed)
        for i in range(count)
    ]
