"""Built-in robots, found by name."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import pinocchio as pin

from problems.exceptions import UnknownRobotError
from problems.robot import Robot
from problems.urdf_robots import URDF_ROBOTS, urdf_robot_factory

PAPER9_LINK_MM = 200.0
PAPER9_JOINTS = 9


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


ROBOTS: dict[str, Callable[[], Robot]] = {
    "paper9": build_paper9,
    "paper9-planar": lambda: build_paper9(pitch_only=True),
    **{name: urdf_robot_factory(name) for name in URDF_ROBOTS},  # panda, ur5, g1 (metres)
}


@cache
def get_robot(name: str) -> Robot:
    """The built-in robot called ``name`` (built once per process)."""
    try:
        factory = ROBOTS[name]
    except KeyError:
        raise UnknownRobotError(
            f"unknown robot {name!r}; built-in robots: {', '.join(sorted(ROBOTS))}"
        ) from None
    return factory()
