"""The serial chain from a robot's root to one frame, as single-frame libraries (TRAC-IK, the
Robotics Toolbox) load it: a URDF text in metres, its root and tip links, and where the
chain's joints sit in the robot's q.

A robot loaded from a URDF (the built-in ``panda``, ``ur5``, ``g1`` of example-robot-data, or
a user's file) hands the libraries **that same file**, when the chain in it is the chain of
the Pinocchio model: the tip frame is one of its links and the joints from the root link to
it are the model's, in order (no joint locked on the way, no added frame as the tip). Any
other robot, e.g. ``paper9`` (built in code, millimetres), gets a URDF generated from its
Pinocchio model: one link per joint, the joint placements and axes as they are, lengths in
metres, the limits of the model (a revolute joint without limits is ``continuous``).

Either way the joint limits the adapters use are the Pinocchio model's (:attr:`lower`,
:attr:`upper`), not the file's, and a test checks the libraries' forward kinematics against
Pinocchio's to 1e-9 m and rad on every built-in robot they take.

A URDF ``continuous`` joint is one angle to the libraries and a (cos, sin) pair in the
Pinocchio configuration (a revolute joint on the circle, ``JointModelRUB*``):
:meth:`SerialChain.library_q` gives its angle, ``atan2(sin, cos)`` in (-pi, pi], and
:meth:`SerialChain.robot_q` its pair again; it has no limits (``-inf``, ``+inf``).
"""

from __future__ import annotations

import weakref
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ikbench.problems import Robot
from ikbench.problems.exceptions import IkBenchError
from ikbench.problems.robot_data import DISTRIBUTION, example_robot_urdf

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


class UnsupportedChainError(IkBenchError, ValueError):
    """The chain to a frame has a joint a single-frame library cannot load as one URDF
    joint (only revolute, continuous and prismatic joints of one axis are)."""


@dataclass(frozen=True)
class SerialChain:
    """The chain from the root to one frame.

    Attributes:
        frame: The tip frame of the robot.
        q_index: Index in the robot's q of each chain joint, root to tip (of the cos of a
            continuous joint, whose sin follows it).
        lower: Lower limit of each chain joint from the Pinocchio model, rad or m
            (``-inf``: none, as for every continuous joint).
        upper: Upper limit of each chain joint (``+inf``: none).
        urdf_text: The URDF the libraries load, metres.
        base_link: Root link of that URDF (the robot's world frame).
        tip_link: The link of ``frame`` in that URDF.
        from_source: Whether the URDF is the robot's own file (else generated).
        circle: Positions in the chain of its continuous joints (their q a (cos, sin) pair).
    """

    frame: str
    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    urdf_text: str
    base_link: str
    tip_link: str
    from_source: bool
    circle: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))

    @property
    def n(self) -> int:
        """Number of chain joints."""
        return int(self.q_index.size)

    def library_q(self, q: np.ndarray) -> np.ndarray:
        """The chain's joint values (rad, m) of a robot configuration; a continuous joint's
        angle in (-pi, pi]."""
        q = np.asarray(q, dtype=float)
        values = q[self.q_index]
        if self.circle.size:
            cos_at = self.q_index[self.circle]
            values[self.circle] = np.arctan2(q[cos_at + 1], q[cos_at])
        return values

    def robot_q(self, q_chain: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """``q0`` with the chain's joints set to ``q_chain`` (a continuous joint's angle as
        its (cos, sin) pair)."""
        q = np.array(q0, dtype=float)
        q_chain = np.asarray(q_chain, dtype=float)
        q[self.q_index] = q_chain
        if self.circle.size:
            cos_at, angle = self.q_index[self.circle], q_chain[self.circle]
            q[cos_at], q[cos_at + 1] = np.cos(angle), np.sin(angle)
        return q


def path_joints(robot: Robot, frame: str) -> list[int]:
    """Pinocchio joint ids from the root to ``frame``'s parent joint, root first."""
    joint = robot.model.frames[robot.frame_id(frame)].parentJoint
    path = []
    while joint > 0:
        path.append(joint)
        joint = robot.model.parents[joint]
    return path[::-1]


def urdf_joint_kind(
    model: pin.Model, joint: int, robot_name: str = ""
) -> tuple[str, tuple[float, float, float]]:
    """URDF type (``revolute``, ``continuous`` or ``prismatic``) and axis of a joint of
    ``model`` (``continuous``: on the circle, a (cos, sin) pair in q); the one reading of a
    Pinocchio joint for every generated URDF (this module's chains, the whole-tree
    :mod:`~ikbench.methods.adapters.model_urdf`).

    Raises:
        UnsupportedChainError: the joint is none of these (e.g. spherical, a free flyer).
    """
    jmodel = model.joints[joint]
    name = jmodel.shortname()
    for prefix, kind in (("JointModelR", "revolute"), ("JointModelP", "prismatic")):
        if name in (prefix + "X", prefix + "Y", prefix + "Z"):
            return kind, _AXES[name[-1]]
    if name in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return "continuous", _AXES[name[-1]]
    axis = tuple(float(a) for a in jmodel.extract().axis) if "Unaligned" in name else ()
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        return ("revolute" if "Revolute" in name else "prismatic"), axis  # type: ignore[return-value]
    if name == "JointModelRevoluteUnboundedUnaligned":
        return "continuous", axis  # type: ignore[return-value]
    raise UnsupportedChainError(
        f"joint {model.names[joint]!r}{f' of {robot_name!r}' if robot_name else ''} is a "
        f"{name}; a generated URDF takes revolute, continuous and prismatic joints of one axis"
    )


def _numbers(values: Sequence[float] | np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


def _origin(placement: pin.SE3, metres: float) -> str:
    xyz = _numbers(placement.translation * metres)
    return f'<origin xyz="{xyz}" rpy="{_numbers(pin.rpy.matrixToRpy(placement.rotation))}"/>'


def generated_urdf(robot: Robot, frame: str) -> tuple[str, str, str]:
    """A URDF of the chain from the root to ``frame`` from the Pinocchio model, in metres:
    the text, its root link (``world``) and its tip link (``frame``)."""
    model, metres = robot.model, robot.mm_per_unit / 1000.0
    lower, upper = robot.lower_limits, robot.upper_limits
    lines = [f'<robot name="{robot.name}">', '  <link name="world"/>']
    parent = "world"
    for joint in path_joints(robot, frame):
        kind, axis = urdf_joint_kind(model, joint, robot.name)
        name, idx = model.names[joint], model.joints[joint].idx_q
        scale = metres if kind == "prismatic" else 1.0
        bounded = kind != "continuous" and np.isfinite(lower[idx]) and np.isfinite(upper[idx])
        urdf_type = kind if bounded or kind == "prismatic" else "continuous"
        limit = (
            f'<limit lower="{float(lower[idx] * scale)!r}" upper="{float(upper[idx] * scale)!r}" '
            'effort="1" velocity="1"/>'
            if bounded
            else ""
        )
        child = f"{name}_link"
        lines += [
            f'  <joint name="{name}" type="{urdf_type}">',
            f'    <parent link="{parent}"/><child link="{child}"/>',
            f"    {_origin(model.jointPlacements[joint], metres)}",
            f'    <axis xyz="{_numbers(np.array(axis))}"/>{limit}',
            "  </joint>",
            f'  <link name="{child}"/>',
        ]
        parent = child
    placement = model.frames[robot.frame_id(frame)].placement
    tip = f"{frame}_tip" if frame in ("world", parent) else frame
    lines += [
        f'  <joint name="{tip}_fixed" type="fixed">',
        f'    <parent link="{parent}"/><child link="{tip}"/>{_origin(placement, metres)}',
        "  </joint>",
        f'  <link name="{tip}"/>',
        "</robot>",
    ]
    return "\n".join(lines) + "\n", "world", tip


def source_urdf(robot: Robot) -> Path | None:
    """The URDF file a robot was loaded from (None: built in code)."""
    prefix = f"{DISTRIBUTION}:"
    if robot.source.startswith(prefix):
        return example_robot_urdf(robot.source[len(prefix) :])
    path = Path(robot.source)
    return path if path.suffix.lower() == ".urdf" and path.is_file() else None


def _urdf_path(root: ET.Element, tip: str) -> tuple[str, list[str]] | None:
    """Root link and moving joints (names, root first) from the root of a URDF to ``tip``."""
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    links = {link.get("name") for link in root.findall("link")}
    if tip not in links:
        return None
    moving, link = [], tip
    while link in joints:
        joint = joints[link]
        if joint.get("type") != "fixed":
            moving.append(joint.get("name", ""))
        parent = joint.find("parent")
        parent_link = None if parent is None else parent.get("link")
        if parent_link is None:  # a malformed joint: no chain through it
            return None
        link = parent_link
    return link, moving[::-1]


def _from_source(robot: Robot, frame: str) -> tuple[str, str, str] | None:
    """The robot's own URDF text, root and tip link, if its chain to ``frame`` is the model's."""
    path = source_urdf(robot)
    body = robot.model.frames[robot.frame_id(frame)].type == pin.FrameType.BODY
    if path is None or not body or robot.length_unit != "m":
        return None
    text = path.read_text(encoding="utf-8")
    found = _urdf_path(ET.fromstring(text), frame)
    names = [robot.model.names[j] for j in path_joints(robot, frame)]
    if found is None or found[1] != names:
        return None
    return text, found[0], frame


_CHAINS: weakref.WeakKeyDictionary[Robot, dict[str, SerialChain]] = weakref.WeakKeyDictionary()


def serial_chain(robot: Robot, frame: str) -> SerialChain:
    """The chain of ``robot`` to ``frame`` (built once per Robot object and frame)."""
    per_robot = _CHAINS.setdefault(robot, {})
    if frame not in per_robot:
        joints = path_joints(robot, frame)
        kinds = [urdf_joint_kind(robot.model, j, robot.name)[0] for j in joints]
        q_index = np.array([robot.model.joints[j].idx_q for j in joints], dtype=np.intp)
        circle = np.flatnonzero([k == "continuous" for k in kinds]).astype(np.intp)
        lower, upper = robot.lower_limits[q_index], robot.upper_limits[q_index]
        lower[circle], upper[circle] = -np.inf, np.inf
        source = _from_source(robot, frame)
        text, base, tip = source or generated_urdf(robot, frame)
        per_robot[frame] = SerialChain(
            frame=frame,
            q_index=q_index,
            lower=lower,
            upper=upper,
            urdf_text=text,
            base_link=base,
            tip_link=tip,
            from_source=source is not None,
            circle=circle,
        )
    return per_robot[frame]
