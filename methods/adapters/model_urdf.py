"""A URDF of a robot's whole Pinocchio model, for a library that loads the whole tree (placo):
one link per joint, the joint placements and axes as they are, lengths in metres, the
model's limits, and one fixed link per target frame at its placement.

Generated from the model rather than taken from the robot's file, so that locked joints,
added frames and a robot built in code in millimetres (``paper9``) come out the same way;
no visual, collision or inertial element (nothing to resolve). A free-flyer root joint is
left out: the library adds its own floating base at the root link (:class:`ModelUrdf`
says whether the robot has one). Tests check the library's forward kinematics against
Pinocchio's to 1e-9 on every built-in robot.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ikbench.methods.adapters.serial_chain import (
    UnsupportedChainError,
    _numbers,
    _origin,
    urdf_joint_kind,
)
from ikbench.problems import Robot

ROOT_LINK = "ikbench_root"
UNBOUNDED = 1e9  # the limit (rad, m) of a one-coordinate joint without limits


@dataclass(frozen=True)
class ModelUrdf:
    """The generated URDF of a robot and target frames.

    Attributes:
        text: The URDF, metres.
        frame_links: The link of each requested frame, in order (a fixed link named as the
            frame, at its placement).
        joints: (name, idx_q, nq) of every joint but a free-flyer root, in model order.
        floating_base: Whether the robot's root is a free flyer (left out of the URDF).
    """

    text: str
    frame_links: tuple[str, ...]
    joints: tuple[tuple[str, int, int], ...]
    floating_base: bool


def _build(robot: Robot, frames: tuple[str, ...]) -> ModelUrdf:
    model, metres = robot.model, robot.mm_per_unit / 1000.0
    lower, upper = robot.lower_limits, robot.upper_limits
    floating = robot.has_floating_base
    link = {0: ROOT_LINK}
    lines = [f'<robot name="{robot.name}">', f'  <link name="{ROOT_LINK}"/>']
    joints = []
    for joint in range(1, model.njoints):
        name, idx = model.names[joint], model.joints[joint].idx_q
        if floating and joint == 1:  # the free flyer: the library's own floating base
            if not model.jointPlacements[joint].isIdentity():
                raise UnsupportedChainError("a free-flyer root with a placement")
            link[joint] = ROOT_LINK
            continue
        kind, axis = urdf_joint_kind(model, joint, robot.name)
        joints.append((name, int(idx), int(model.joints[joint].nq)))
        scale = metres if kind == "prismatic" else 1.0
        # a one-coordinate joint without limits keeps one coordinate: a URDF "continuous"
        # would become a (cos, sin) joint, so it is a revolute joint with far limits
        low = float(lower[idx]) if np.isfinite(lower[idx]) else -UNBOUNDED
        high = float(upper[idx]) if np.isfinite(upper[idx]) else UNBOUNDED
        bounds = f'lower="{low * scale!r}" upper="{high * scale!r}"'
        limit = "" if kind == "continuous" else f'<limit {bounds} effort="1" velocity="1"/>'

        urdf_type = kind
        link[joint] = f"{name}_ikbench_link"
        lines += [
            f'  <joint name="{name}" type="{urdf_type}">',
            f'    <parent link="{link[model.parents[joint]]}"/><child link="{link[joint]}"/>',
            f"    {_origin(model.jointPlacements[joint], metres)}",
            f'    <axis xyz="{_numbers(axis)}"/>{limit}',
            "  </joint>",
            f'  <link name="{link[joint]}"/>',
        ]
    taken = set(link.values())
    for frame in dict.fromkeys(frames):
        if frame in taken:
            raise UnsupportedChainError(f"frame {frame!r} has the name of a generated link")
        placed = model.frames[robot.frame_id(frame)]
        child = frame
        lines += [
            f'  <joint name="{child}__fixed" type="fixed">',
            f'    <parent link="{link[placed.parentJoint]}"/><child link="{child}"/>'
            f"{_origin(placed.placement, metres)}",
            "  </joint>",
            f'  <link name="{child}"/>',
        ]
    lines.append("</robot>")
    return ModelUrdf("\n".join(lines) + "\n", tuple(frames), tuple(joints), floating)


_URDFS: weakref.WeakKeyDictionary[Robot, dict[tuple[str, ...], ModelUrdf]] = (
    weakref.WeakKeyDictionary()
)


def model_urdf(robot: Robot, frames: Sequence[str]) -> ModelUrdf:
    """The URDF of ``robot`` with a link for each of ``frames`` (built once per Robot object
    and frames)."""
    key = tuple(frames)
    per_robot = _URDFS.setdefault(robot, {})
    if key not in per_robot:
        per_robot[key] = _build(robot, key)
    return per_robot[key]
