"""The generated problem families, one class each: which targets a family puts on a robot,
on which level, and how it starts and stops. Adding a family is one class here.

Layouts name frames by role (:class:`ikbench.problems.catalog.FrameRoles`), so a family
applies to every built-in robot: a serial arm (tool and a frame on its chain) or a
two-armed robot (``second_tool``; both hands and a torso).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ikbench.problems.catalog import CatalogRobot
from ikbench.problems.family import Draw, Family, StartChoice, TaskSpec
from ikbench.problems.problem import Problem
from ikbench.problems.robot import Robot
from ikbench.problems.sampling import random_configuration

POSE_AND_MID_DOF = 9  # a full tool pose (6) plus a mid-frame position (3)


def _two_armed(entry: CatalogRobot) -> bool:
    return entry.roles.second_tool is not None


class Reachable(Family):
    """All targets from one configuration.

    On an arm with at least 9 joints: tool pose (level 0), then the mid frame's position
    (the paper's Target 1 + Target 2); on fewer joints: tool position, then tool pose. On a
    two-armed robot the torso pose comes first: it fixes the waist, then each arm reaches its
    hand (hands first with the torso last makes the problem a global search over the waist:
    measured, no method met all three levels from random starts in 500 iterations).
    """

    name = "reachable"
    description = "all targets from FK of one random configuration; rule on all levels"

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        r = entry.roles
        if _two_armed(entry):
            assert r.torso is not None and r.second_tool is not None
            return (
                TaskSpec(r.torso, 0, True),
                TaskSpec(r.tool, 1, True),
                TaskSpec(r.second_tool, 2, True),
            )
        if robot.nq >= POSE_AND_MID_DOF:
            return (TaskSpec(r.tool, 0, True), TaskSpec(r.mid, 1, False))
        return (TaskSpec(r.tool, 0, False), TaskSpec(r.tool, 1, True))


class SingularStart(Reachable):
    """The reachable layout from the robot's singular configuration."""

    def applies_to(self, entry: CatalogRobot) -> bool:
        return super().applies_to(entry) and entry.singular_q0_rad is not None

    name = "singular-start"
    description = (
        "reachable targets, q0 a singular configuration (stretched or folded); rule on all levels"
    )
    q0 = "singular"
    tags = ("singular",)


class Conflict(Family):
    """Level 0 reachable, a lower-level position from an independent configuration, in
    certified conflict with a level-0 target."""

    name = "conflict"
    description = (
        "level 0 reachable, lower level from an independent configuration, conflict "
        "certified by a distance bound; rule on level 0"
    )
    rule_levels = (0,)
    tags = ("conflict",)

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        r = entry.roles
        conflicting = TaskSpec(r.mid, 1, False, "b", far_from=r.tool)
        if _two_armed(entry):
            assert r.second_tool is not None
            return (TaskSpec(r.tool, 0, True), TaskSpec(r.second_tool, 0, True), conflicting)
        return (TaskSpec(r.tool, 0, True), conflicting)


class Unreachable(Family):
    """A level-0 pose whose position lies beyond the frame's reach bound."""

    name = "unreachable"
    description = (
        "level-0 position at 1.1-1.3x the frame's reach bound; rule on level 0 is "
        "unattainable by design, compare energy_gap_l0"
    )
    rule_levels = (0,)
    max_iter = 300
    tags = ("unreachable",)

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        r = entry.roles
        lower = TaskSpec(r.second_tool, 1, True) if r.second_tool else TaskSpec(r.mid, 1, False)
        return (TaskSpec(r.tool, 0, True, beyond_reach=True), lower)


class Multilevel(Family):
    """Three levels (Appendix 2) mixing position-only and full-pose targets."""

    name = "multilevel"
    description = (
        "three levels (Appendix 2), position-only and full-pose targets; levels 0-1 "
        "satisfiable, level 2 certified in conflict; rule on levels 0 and 1"
    )
    rule_levels = (0, 1)
    max_iter = 1000

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        r = entry.roles
        conflicting = TaskSpec(r.tool, 2, True, "b", far_from=r.tool)
        if _two_armed(entry):
            assert r.torso is not None and r.second_tool is not None
            top = (TaskSpec(r.tool, 0, False), TaskSpec(r.second_tool, 0, False))
            return (*top, TaskSpec(r.torso, 1, True), conflicting)
        return (TaskSpec(r.tool, 0, False), TaskSpec(r.mid, 1, False), conflicting)


class Pose(Family):
    """TRAC-IK's benchmark: one full-pose target on the tool frame from the FK of a random
    configuration, q0 at the middle of the joint ranges, success at TRAC-IK's tolerance
    (1e-5 m and rad; ikbench's 0.1 mm / 0.01 deg is recorded too), 100 updates per start."""

    name = "pose"
    description = (
        "TRAC-IK's protocol: a random reachable tool pose, q0 mid-range, rule 1e-5 m and rad"
    )
    q0: ClassVar[StartChoice] = "mid"
    tolerance = "tracik"
    counts = {"quick": 4, "standard": 200, "full": 1000}
    # a start gives up after 100 updates, so that restarts can use a budget: 95 % of the
    # verified single starts of every method but multiplier took <= 65 (Panda and UR5)
    max_iter = 100

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        return (TaskSpec(entry.roles.tool, 0, True),)


class PoseRandomStart(Pose):
    """The pose protocol from a random q0."""

    name = "pose-random-start"
    description = "as 'pose', q0 a random configuration"
    q0: ClassVar[StartChoice] = "random"
    counts = Family.counts


class WholeBody(Family):
    """What mink, pink and placo users solve: a humanoid standing on its floating base keeps
    both feet in full pose (level 0) while its hands (level 1) and torso (level 2) reach
    poses of a configuration with random waist and arms (legs and base at neutral, so the
    feet stay where they stand), from the neutral standing configuration, joint limits on."""

    name = "whole-body"
    description = (
        "floating-base humanoid standing at neutral: feet in full pose (level 0), hands (1), "
        "torso (2) from random waist and arms; rule on all levels"
    )
    q0 = "neutral"

    def applies_to(self, entry: CatalogRobot) -> bool:
        return entry.floating_base and entry.roles.left_foot is not None

    def draw(self, entry: CatalogRobot) -> Draw:
        left, right = entry.roles.left_foot, entry.roles.right_foot
        assert left is not None and right is not None  # applies_to() checked it
        feet = (left, right)

        def arms_and_waist(robot: Robot, rng: np.random.Generator) -> np.ndarray:
            x = robot.coordinates(random_configuration(robot, rng))
            for frame in feet:
                joint = robot.model.frames[robot.frame_id(frame)].parentJoint
                while joint > 0:  # the leg, up to and including the free flyer: neutral
                    j = robot.model.joints[joint]
                    x[j.idx_v : j.idx_v + j.nv] = 0.0
                    joint = robot.model.parents[joint]
            return robot.configuration(x)

        return arms_and_waist

    def layout(self, entry: CatalogRobot, robot: Robot) -> tuple[TaskSpec, ...]:
        r = entry.roles
        assert r.left_foot and r.right_foot and r.second_tool and r.torso
        feet = (TaskSpec(r.left_foot, 0, True), TaskSpec(r.right_foot, 0, True))
        hands = (TaskSpec(r.tool, 1, True), TaskSpec(r.second_tool, 1, True))
        return (*feet, *hands, TaskSpec(r.torso, 2, True))


FAMILIES: dict[str, Family] = {
    family.name: family
    for family in (
        Reachable(),
        Conflict(),
        Unreachable(),
        SingularStart(),
        Multilevel(),
        Pose(),
        PoseRandomStart(),
        WholeBody(),
    )
}


def get_family(name: str) -> Family:
    """The family called ``name``."""
    try:
        return FAMILIES[name]
    except KeyError:
        raise KeyError(f"unknown family {name!r}; families: {', '.join(FAMILIES)}") from None


def generate(
    family: str, count: int, seed: int | None = None, robots: Sequence[str] | None = None
) -> list[Problem]:
    """``count`` problems of ``family`` spread round robin over ``robots``."""
    return get_family(family).generate(count, seed, robots)
