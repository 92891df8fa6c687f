"""Which targets each problem family puts on each shipped robot, and on which level.

A layout is a tuple of :class:`TaskSpec`; the generators in :mod:`problems.generators`
turn it into targets. ``source`` says which random configuration a target is taken from:
``"a"`` for the configuration that makes the high levels satisfiable, ``"b"`` for an
independent one (a conflicting target). ``far_from`` names a higher-priority target frame
the target must provably be incompatible with (see :mod:`problems.bounds`), and
``beyond_reach`` pushes the target position outside the frame's reach.

Design rule for jointly satisfiable levels: the position/orientation constraints drawn from
configuration ``"a"`` never outnumber the joints, so their solution set is a manifold that a
local method can find from any start, not an isolated point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

FAMILIES: tuple[str, ...] = ("reachable", "conflict", "unreachable", "singular-start", "multilevel")
SHIPPED_ROBOTS: tuple[str, ...] = ("paper9", "paper9-planar", "panda", "ur5", "g1")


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


def _arm_layouts(ee: str, mid: str, redundant_for_mid: bool) -> dict[str, tuple[TaskSpec, ...]]:
    """Layouts of a serial arm with end effector ``ee`` and an intermediate frame ``mid``.

    ``redundant_for_mid``: whether the arm has enough joints (>= 9) for a full ee pose plus
    a mid-frame position from the same configuration (the paper's Target 1 + Target 2).
    Otherwise the reachable two-level task is ee position (level 0) then ee pose (level 1).
    """
    if redundant_for_mid:
        reachable = (TaskSpec(ee, 0, True), TaskSpec(mid, 1, False))
    else:
        reachable = (TaskSpec(ee, 0, False), TaskSpec(ee, 1, True))
    return {
        "reachable": reachable,
        "singular-start": reachable,
        "conflict": (TaskSpec(ee, 0, True), TaskSpec(mid, 1, False, "b", far_from=ee)),
        "unreachable": (TaskSpec(ee, 0, True, beyond_reach=True), TaskSpec(mid, 1, False)),
        "multilevel": (
            TaskSpec(ee, 0, False),
            TaskSpec(mid, 1, False),
            TaskSpec(ee, 2, True, "b", far_from=ee),
        ),
    }


def _humanoid_layouts(
    left: str, right: str, torso: str, left_elbow: str
) -> dict[str, tuple[TaskSpec, ...]]:
    """Layouts of a two-armed upper body: both hands and a torso target on different levels.

    In ``reachable`` the torso pose comes first: it fixes the waist, then each arm reaches
    its hand. (Hands first with the torso last makes the problem a global search over the
    waist: measured, no method met all three levels from random starts in 500 iterations.)
    """
    reachable = (TaskSpec(torso, 0, True), TaskSpec(left, 1, True), TaskSpec(right, 2, True))
    return {
        "reachable": reachable,
        "singular-start": reachable,
        "conflict": (
            TaskSpec(left, 0, True),
            TaskSpec(right, 0, True),
            TaskSpec(left_elbow, 1, False, "b", far_from=left),
        ),
        "unreachable": (TaskSpec(left, 0, True, beyond_reach=True), TaskSpec(right, 1, True)),
        "multilevel": (
            TaskSpec(left, 0, False),
            TaskSpec(right, 0, False),
            TaskSpec(torso, 1, True),
            TaskSpec(left, 2, True, "b", far_from=left),
        ),
    }


# Singular start configurations (rad) of the ``singular-start`` family: the 6-D Jacobian of
# the robot's SINGULAR_FRAME (position rows divided by the reach) loses rank there. paper9 and
# paper9-planar: straight up (the paper's q0). ur5: all zeros, arm stretched horizontally
# (elbow and wrist singular). panda: straight up (joints 1 and 3 aligned) with the wrist
# folded so that the TCP lies on the joint-1 axis (found by minimising the smallest singular
# value over joints 4 and 6). g1: the left arm cannot stretch its elbow within the limits;
# this configuration was found by minimising the smallest singular value of the left-hand
# Jacobian over waist and left-arm joints (right arm at 0). The test suite checks the rank
# loss against random configurations.
SINGULAR_FRAME: dict[str, str] = {  # the frame whose Jacobian is singular at SINGULAR_Q0_RAD
    "paper9": "ee",
    "paper9-planar": "ee",
    "panda": "panda_hand_tcp",
    "ur5": "tool0",
    "g1": "left_rubber_hand",
}
SINGULAR_Q0_RAD: dict[str, tuple[float, ...]] = {
    "paper9": (0.0,) * 9,
    "paper9-planar": (0.0,) * 9,
    "panda": (0.0, 0.0, 0.0, -0.12602461, 0.0, 3.36966652, 0.0),
    "ur5": (0.0,) * 6,
    "g1": (
        *(1.310506, 0.43994, 0.345064),  # waist yaw, roll, pitch
        *(-3.087163, 1.061944, -1.35018, 1.46358, 0.872741, 1.080179, -0.145759),  # left arm
        *(0.0,) * 7,  # right arm
    ),
}

LAYOUTS: dict[str, dict[str, tuple[TaskSpec, ...]]] = {
    "paper9": _arm_layouts("ee", "link6_centre", redundant_for_mid=True),
    "paper9-planar": _arm_layouts("ee", "link6_centre", redundant_for_mid=True),
    "panda": _arm_layouts("panda_hand_tcp", "panda_link4", redundant_for_mid=False),
    "ur5": _arm_layouts("tool0", "forearm_link", redundant_for_mid=False),
    "g1": _humanoid_layouts(
        "left_rubber_hand", "right_rubber_hand", "torso_link", "left_elbow_link"
    ),
}
