"""Real robots from the installed ``example-robot-data`` package (URDF, metres).

The URDF files are located through the installed distribution's file list
(:func:`importlib.metadata.files`), never through an absolute path, and loaded with
Pinocchio as fixed-base kinematic models (no meshes, no free flyer). Joints that are not
part of the benchmark (fingers, legs) are locked at their neutral value, so every model
has revolute/prismatic joints only and ``nq == nv``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from pathlib import Path

from problems.exceptions import IkBenchError
from problems.robot import Robot

DISTRIBUTION = "example-robot-data"
_PACKAGE_XML = "share/example-robot-data/package.xml"


class RobotDataNotFoundError(IkBenchError, FileNotFoundError):
    """The ``example-robot-data`` distribution or one of its URDF files is not installed."""


@dataclass(frozen=True)
class UrdfRobotSpec:
    """How to build one built-in robot from an example-robot-data URDF.

    Attributes:
        name: Robot name in :data:`problems.robots.ROBOTS`.
        urdf: Path of the URDF inside the package's ``robots`` directory.
        frames: Frames offered as targets (end effectors first).
        locked_joints: Joints frozen at their neutral value.
        description: One line for docs and listings.
    """

    name: str
    urdf: str
    frames: tuple[str, ...]
    locked_joints: tuple[str, ...] = ()
    description: str = ""


G1_LEG_JOINTS: tuple[str, ...] = tuple(
    f"{side}_{joint}_joint"
    for side in ("left", "right")
    for joint in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
)

URDF_ROBOTS: dict[str, UrdfRobotSpec] = {
    "panda": UrdfRobotSpec(
        "panda",
        "panda_description/urdf/panda.urdf",
        frames=("panda_hand_tcp", "panda_link4"),
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        description="Franka Panda, 7 arm joints (fingers locked), metres",
    ),
    "ur5": UrdfRobotSpec(
        "ur5",
        "ur_description/urdf/ur5_joint_limited_robot.urdf",
        frames=("tool0", "forearm_link"),
        description="Universal Robots UR5, 6 joints (not redundant: control case), metres",
    ),
    "g1": UrdfRobotSpec(
        "g1",
        "g1_description/urdf/g1_29dof_rev_1_0.urdf",
        frames=("left_rubber_hand", "right_rubber_hand", "torso_link", "left_elbow_link"),
        locked_joints=G1_LEG_JOINTS,
        description="Unitree G1 upper body, fixed pelvis, legs locked: waist 3 + arms 2x7 "
        "joints, metres",
    ),
}


@cache
def example_robot_data_dir() -> Path:
    """The ``robots`` directory of the installed example-robot-data distribution."""
    try:
        files = metadata.files(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        raise RobotDataNotFoundError(f"the {DISTRIBUTION!r} package is not installed") from None
    for file in files:
        if file.as_posix().endswith(_PACKAGE_XML):
            return Path(str(file.locate())).parent / "robots"
    raise RobotDataNotFoundError(f"{DISTRIBUTION!r} is installed but has no {_PACKAGE_XML}")


def example_robot_urdf(relative: str) -> Path:
    """Absolute path of ``relative`` (e.g. ``ur_description/urdf/ur5_robot.urdf``)."""
    path = example_robot_data_dir() / relative
    if not path.is_file():
        raise RobotDataNotFoundError(f"{DISTRIBUTION} has no file {relative!r} ({path})")
    return path


def build_urdf_robot(spec: UrdfRobotSpec, frames: Sequence[str] | None = None) -> Robot:
    """Load ``spec`` as a :class:`Robot` in metres, reach estimated over its frames.

    ``Robot.source`` is the package-relative ``example-robot-data:<urdf>``, so that
    :meth:`Problem.content_hash` does not depend on where the package is installed.
    """
    robot = Robot.from_urdf(
        example_robot_urdf(spec.urdf),
        name=spec.name,
        frames=tuple(frames or spec.frames),
        length_unit="m",
        locked_joints=spec.locked_joints,
    )
    return dataclasses.replace(robot, source=f"{DISTRIBUTION}:{spec.urdf}", _frame_ids={})


def urdf_robot_factory(name: str):
    """A zero-argument builder of built-in URDF robot ``name`` (for ``ROBOTS``)."""
    spec = URDF_ROBOTS[name]
    return lambda: build_urdf_robot(spec)
