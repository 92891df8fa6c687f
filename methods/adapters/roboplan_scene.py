"""roboplan's ``Scene`` of an ikbench robot: the URDF both roboplan solvers (OInK and
SimpleIk) are built on, in metres, and the frames and joints they address.

**The URDF.** Generated from the robot's Pinocchio model, every robot alike
(:mod:`ikbench.methods.adapters.model_urdf`, the generator placo's adapter uses too): one
link per joint of the whole kinematic tree, the joint placements and axes as they are,
lengths in metres (``paper9`` is in mm), the model's limits, and one fixed link per target
frame, named as the frame, at the frame's placement. The robot's own URDF is not used: it
may hold joints the Pinocchio model has locked (the Panda's fingers), and a scene with
other joints would solve another problem. The generated tree has the model's joints in the
model's order (checked when the scene is built, with as many coordinates), so roboplan's q
is the robot's q: a URDF ``continuous`` joint is the same (cos, sin) pair in both, roboplan
being built on Pinocchio too. A revolute joint without limits (``paper9``'s) stays a
one-coordinate ``revolute`` joint with far limits, and no limit constraint is given to the
solvers for such a robot.

**FK agreement.** ``tests/methods/test_roboplan.py`` checks the scene's forward kinematics
(``Scene.forwardKinematics``) against Pinocchio's to 1e-9 m and rad on every built-in robot
and frame the solvers take.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ikbench.methods.adapters.model_urdf import model_urdf
from ikbench.problems import Robot
from ikbench.problems.exceptions import IkBenchError


class SceneMismatchError(IkBenchError, ValueError):
    """roboplan's scene of a robot does not have the robot's joints in the robot's order."""


def robot_urdf(robot: Robot, frames: Sequence[str]) -> str:
    """The URDF of the whole (fixed-base) kinematic tree of ``robot`` in metres, with a fixed
    link named as each frame of ``frames`` (:mod:`ikbench.methods.adapters.model_urdf`)."""
    return model_urdf(robot, tuple(dict.fromkeys(frames))).text


@dataclass(frozen=True)
class RoboplanScene:
    """A robot's roboplan scene.

    Attributes:
        scene: The ``roboplan.core.Scene``.
        joint_names: The scene's joints (the robot's, in the robot's order).
        frames: The frames it has a link for.
        metres_per_unit: Metres per length unit of the robot (1e-3 for ``paper9``).
    """

    scene: Any
    joint_names: tuple[str, ...]
    frames: tuple[str, ...]
    metres_per_unit: float


_SCENES: weakref.WeakKeyDictionary[Robot, dict[tuple[str, ...], RoboplanScene]] = (
    weakref.WeakKeyDictionary()
)


def build_scene(robot: Robot, frames: Sequence[str]) -> RoboplanScene:
    """roboplan's scene of ``robot`` with links for ``frames``.

    Raises:
        SceneMismatchError: the scene's joints are not the robot's, in order, with the
            robot's nq coordinates.
        UnsupportedChainError: a joint is not revolute or prismatic of one coordinate.
    """
    from roboplan.core import Scene, loadUrdfSceneDescriptionFromXml

    frames = tuple(dict.fromkeys(frames))
    scene = Scene(robot.name, loadUrdfSceneDescriptionFromXml(robot_urdf(robot, frames)))
    names = tuple(robot.model.names[1:])
    if tuple(scene.getJointNames()) != names or scene.getCurrentJointPositions().size != robot.nq:
        raise SceneMismatchError(
            f"roboplan's scene of {robot.name!r} has joints {scene.getJointNames()} "
            f"({scene.getCurrentJointPositions().size} coordinates), not the robot's "
            f"{list(names)} ({robot.nq})"
        )
    return RoboplanScene(scene, names, frames, robot.mm_per_unit / 1000.0)


def roboplan_scene(robot: Robot, frames: Sequence[str]) -> RoboplanScene:
    """:func:`build_scene`, once per Robot object and set of frames."""
    per_robot = _SCENES.setdefault(robot, {})
    key = tuple(sorted(set(frames)))
    if key not in per_robot:
        per_robot[key] = build_scene(robot, key)
    return per_robot[key]


def transform_m(position: np.ndarray, rotation: np.ndarray | None, metres: float) -> np.ndarray:
    """A 4x4 homogeneous transform in metres (position in the robot's length unit; identity
    rotation when None)."""
    transform = np.eye(4)
    if rotation is not None:
        transform[:3, :3] = rotation
    transform[:3, 3] = np.asarray(position, dtype=float) * metres
    return transform
