"""The built-in robots: how each is built, which of its frames play which role in the
problem families, and a singular configuration. Adding a robot is one entry here.

``paper9`` is built in code (millimetres); the others are URDF files of the installed
example-robot-data package (metres), loaded as fixed-base kinematic models with the
joints that are not part of the benchmark (fingers, legs) locked at their neutral value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
import pinocchio as pin

from ikbench.problems.exceptions import UnknownRobotError
from ikbench.problems.robot import Robot
from ikbench.problems.robot_data import DISTRIBUTION, example_robot_urdf

PAPER9_LINK_MM = 200.0
PAPER9_JOINTS = 9


@dataclass(frozen=True)
class FrameRoles:
    """Frames of a robot by the role they play in the generated families.

    Attributes:
        tool: The end effector (of a two-armed robot: the left hand).
        mid: A frame on the tool's chain (an elbow; paper9: the sixth link's centre).
        second_tool: The other hand of a two-armed robot, or None.
        torso: A frame between the base and both arms, or None.
        left_foot: The left foot of a legged robot, or None.
        right_foot: The right foot, or None.
    """

    tool: str
    mid: str
    second_tool: str | None = None
    torso: str | None = None
    left_foot: str | None = None
    right_foot: str | None = None

    @property
    def frames(self) -> tuple[str, ...]:
        """Every role's frame: tool, second tool, torso, mid, feet (offered as targets)."""
        roles = (self.tool, self.second_tool, self.torso, self.mid, self.left_foot, self.right_foot)
        return tuple(f for f in roles if f)


@dataclass(frozen=True)
class CatalogRobot:
    """One built-in robot.

    Attributes:
        name: Robot name (``get_robot(name)``).
        description: One line for docs and listings.
        roles: Which frames the problem families put targets on.
        singular_q0_rad: A configuration where the 6-D Jacobian of ``roles.tool`` (position
            rows divided by the reach) loses rank: the ``singular-start`` family's q0, rad
            (None: the robot has none listed, and that family leaves it out).
        urdf: Path inside example-robot-data's ``robots`` directory, or None (built in code).
        locked_joints: URDF joints frozen at their neutral value.
        builder: Builds a robot that is not a URDF.
        floating_base: Whether the URDF is rooted on a free flyer (a humanoid standing on its
            feet); the fixed-base families leave such a robot out.
    """

    name: str
    description: str
    roles: FrameRoles
    singular_q0_rad: tuple[float, ...] | None
    urdf: str | None = None
    locked_joints: tuple[str, ...] = ()
    builder: Callable[[], Robot] | None = None
    floating_base: bool = False

    def build(self) -> Robot:
        """A fresh :class:`Robot`; URDF robots get the package-relative source
        ``example-robot-data:<urdf>``, so that a problem's hash does not depend on where the
        package is installed, and wrap their revolute joints whose range spans at least
        2 pi (:attr:`Robot.full_turn_joints`: the UR5's six, whose limits are +-pi);
        every other bounded joint clamps (Section 6.2)."""
        if self.builder is not None:
            return self.builder()
        assert self.urdf is not None
        robot = Robot.from_urdf(
            example_robot_urdf(self.urdf),
            name=self.name,
            frames=self.roles.frames,
            length_unit="m",
            locked_joints=self.locked_joints,
            source=f"{DISTRIBUTION}:{self.urdf}",
            floating_base=self.floating_base,
        )
        return dataclasses.replace(robot, wrap_joints=robot.full_turn_joints)


def _placement(z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([0.0, 0.0, z]))


def build_paper9(pitch_only: bool = False) -> Robot:
    """The paper's 9-DOF serial robot (Section 6.1, Figure 5), in millimetres.

    A fixed base column of 200 mm along world z, then 9 revolute joints, each followed by a
    200 mm link along the local z axis (L = 2000 mm). Joint axes are our assumption, as
    Figure 5 is not in the text: odd joints (1, 3, 5, 7, 9) rotate about the link's own z
    axis, even joints pitch about the local y axis (``pitch_only`` makes every joint pitch).

    Links are numbered as in the paper: link 1 is the base column and link k (k = 2..10)
    follows joint k-1. This is the numbering under which Section 2's statement holds that
    joints 6-9 do not move the centre of the sixth link. Frames: ``ee`` at the tip of link 10
    (z along the link), ``linkK_centre`` at the middle of link K, ``jointK`` at joint K.
    """
    model = pin.Model()
    model.name = "paper9-planar" if pitch_only else "paper9"
    link = PAPER9_LINK_MM
    parent = 0
    frame_types = pin.FrameType.OP_FRAME
    model.addFrame(pin.Frame("link1_centre", 0, 0, _placement(link / 2), frame_types))
    for k in range(1, PAPER9_JOINTS + 1):
        axis = pin.JointModelRY() if (pitch_only or k % 2 == 0) else pin.JointModelRZ()
        parent = model.addJoint(parent, axis, _placement(link), f"joint{k}")
        model.addJointFrame(parent, -1)
        model.addFrame(
            pin.Frame(f"link{k + 1}_centre", parent, 0, _placement(link / 2), frame_types)
        )
    model.addFrame(pin.Frame("ee", parent, 0, _placement(link), frame_types))
    return Robot(
        name=model.name,
        model=model,
        length_unit="mm",
        reach=link * (PAPER9_JOINTS + 1),
        frames=("ee", "link6_centre"),
        source="code:" + model.name,
    )


G1_LEG_JOINTS: tuple[str, ...] = tuple(
    f"{side}_{joint}_joint"
    for side in ("left", "right")
    for joint in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
)
PAPER9_ROLES = FrameRoles(tool="ee", mid="link6_centre")

# Singular starts: paper9 and paper9-planar straight up (the paper's q0); ur5 all zeros, arm
# stretched horizontally (elbow and wrist singular); panda straight up (joints 1 and 3
# aligned) with the wrist folded so that the TCP lies on the joint-1 axis (found by
# minimising the smallest singular value over joints 4 and 6); g1: the left arm cannot
# stretch its elbow within the limits, so this configuration was found by minimising the
# smallest singular value of the left-hand Jacobian over waist and left-arm joints (right
# arm at 0). The test suite checks the rank loss against random configurations.
ROBOTS: dict[str, CatalogRobot] = {
    entry.name: entry
    for entry in (
        CatalogRobot(
            "paper9",
            "the paper's 9-DOF arm (Section 6.1), millimetres",
            PAPER9_ROLES,
            (0.0,) * 9,
            builder=build_paper9,
        ),
        CatalogRobot(
            "paper9-planar",
            "paper9 with every joint pitching (a planar arm), millimetres",
            PAPER9_ROLES,
            (0.0,) * 9,
            builder=lambda: build_paper9(pitch_only=True),
        ),
        CatalogRobot(
            "panda",
            "Franka Panda, 7 arm joints (fingers locked), metres",
            FrameRoles(tool="panda_hand_tcp", mid="panda_link4"),
            (0.0, 0.0, 0.0, -0.12602461, 0.0, 3.36966652, 0.0),
            urdf="panda_description/urdf/panda.urdf",
            locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        ),
        CatalogRobot(
            "ur5",
            "Universal Robots UR5, 6 joints (not redundant: control case), metres",
            FrameRoles(tool="tool0", mid="forearm_link"),
            (0.0,) * 6,
            urdf="ur_description/urdf/ur5_joint_limited_robot.urdf",
        ),
        CatalogRobot(
            "g1",
            "Unitree G1 upper body, fixed pelvis, legs locked: waist 3 + arms 2x7 joints, metres",
            FrameRoles(
                tool="left_rubber_hand",
                mid="left_elbow_link",
                second_tool="right_rubber_hand",
                torso="torso_link",
            ),
            (
                *(1.310506, 0.43994, 0.345064),  # waist yaw, roll, pitch
                *(-3.087163, 1.061944, -1.35018, 1.46358, 0.872741, 1.080179, -0.145759),
                *(0.0,) * 7,  # right arm
            ),
            urdf="g1_description/urdf/g1_29dof_rev_1_0.urdf",
            locked_joints=G1_LEG_JOINTS,
        ),
        CatalogRobot(
            "g1-floating",
            "Unitree G1 whole body on a floating base: free flyer + 29 joints (legs, waist, "
            "arms), metres",
            FrameRoles(
                tool="left_rubber_hand",
                mid="left_elbow_link",
                second_tool="right_rubber_hand",
                torso="torso_link",
                left_foot="left_ankle_roll_link",
                right_foot="right_ankle_roll_link",
            ),
            None,
            urdf="g1_description/urdf/g1_29dof_rev_1_0.urdf",
            floating_base=True,
        ),
    )
}
SHIPPED_ROBOTS: tuple[str, ...] = tuple(ROBOTS)


@cache
def get_robot(name: str) -> Robot:
    """The built-in robot called ``name`` (built once per process)."""
    try:
        entry = ROBOTS[name]
    except KeyError:
        raise UnknownRobotError(
            f"unknown robot {name!r}; built-in robots: {', '.join(sorted(ROBOTS))}"
        ) from None
    return entry.build()
