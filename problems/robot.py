"""Robots: a Pinocchio model, its length unit, the frames targets may name, and how its joint
limits are kept."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ikbench.problems.arithmetic import norm3
from ikbench.problems.exceptions import ProblemDefinitionError, UnknownFrameError
from ikbench.problems.pickled_once import PickledOnce
from ikbench.problems.urdf import add_frame, lock_joints, parse_urdf

LengthUnit = Literal["mm", "m"]
MM_PER_UNIT: dict[str, float] = {"mm": 1.0, "m": 1000.0}
LIMIT_POLICIES = ("clamp", "wrap")

# Pinocchio stores "no limit" as +-DBL_MAX; anything this large is treated as unlimited.
_NO_LIMIT = 1e300


@dataclass(frozen=True)
class ExtraFrame:
    """A frame added to a robot's model, fixed to an existing frame (e.g. a tool centre point).

    Attributes:
        name: Name of the new frame.
        parent: The existing frame it is fixed to.
        translation: Its origin in the parent frame, length unit, shape (3,).
        rotation: Its orientation in the parent frame (3x3, new frame to parent), or None for
            the parent's orientation.
    """

    name: str
    parent: str
    translation: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...] | None = None


LIMIT_TOLERANCE = 1e-6  # rad or length unit: a configuration further outside is not a solution


@dataclass(frozen=True)
class JointBounds:
    """The bounded one-coordinate joints (revolute, prismatic) of a robot.

    Attributes:
        names: Joint names.
        q_index: Each joint's index in q.
        v_index: Each joint's index in a velocity (a step dq, a Jacobian column).
        lower: Lower limit, rad or length unit (``-inf`` if none).
        upper: Upper limit (``+inf`` if none).
        wrap: Whether the joint wraps modulo 2 pi into its range instead of clamping.
    """

    names: tuple[str, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    wrap: np.ndarray


@dataclass(frozen=True, eq=False)
class Robot(PickledOnce):
    """A kinematic chain or tree; its configurations may live on a manifold.

    Revolute and prismatic joints have one coordinate each; a continuous joint has two
    (cos, sin) and a free flyer seven (position, unit quaternion), for one and six degrees of
    freedom. Configurations q have ``nq`` entries, steps and Jacobian columns ``nv``; a step is
    applied with ``pin.integrate`` (plain addition on robots that are vector spaces).
    A robot pickles once and restores once per process (:class:`PickledOnce`); its URDF
    models are built by :mod:`ikbench.problems.urdf`.

    Attributes:
        name: Short identifier, e.g. ``paper9`` or ``panda``.
        model: Pinocchio model.
        length_unit: Unit of every length in the model and in the targets, ``"mm"`` or ``"m"``.
        reach: Characteristic length L of the robot (the paper's total length), in
            ``length_unit``. Used by the spring rules of Eq. 36-38.
        frames: Frame names that targets may refer to (all model frames are accepted; this
            tuple lists the ones worth offering, e.g. end effectors).
        source: Where the model came from (``"code:paper9"`` or a URDF path).
        locked_joints: Joints of the source frozen when the robot was built, with the value
            they were frozen at (rad or length unit; None: neutral).
        extra_frames: Frames added to the source's model.
        wrap_joints: Bounded revolute joints whose range spans at least 2 pi and that wrap
            modulo 2 pi into it when a step leaves it; every other bounded joint is clamped
            (Section 6.2).
    """

    name: str
    model: pin.Model
    length_unit: LengthUnit
    reach: float
    frames: tuple[str, ...] = ()
    source: str = "code"
    locked_joints: tuple[tuple[str, float | None], ...] = ()
    extra_frames: tuple[ExtraFrame, ...] = ()
    wrap_joints: tuple[str, ...] = ()
    _frame_ids: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.length_unit not in MM_PER_UNIT:
            raise ProblemDefinitionError(
                "robot.length_unit", f"must be 'mm' or 'm', got {self.length_unit!r}"
            )
        if not (np.isfinite(self.reach) and self.reach > 0):
            raise ProblemDefinitionError(
                "robot.reach", f"must be a positive length, got {self.reach}"
            )
        frame_ids = {f.name: i for i, f in enumerate(self.model.frames)}
        object.__setattr__(self, "_frame_ids", frame_ids)
        for name in self.frames:
            self.frame_id(name, "robot.frames")
        object.__setattr__(self, "wrap_joints", tuple(self.wrap_joints))
        bounds = self.bounds
        for joint in self.wrap_joints:
            if joint not in bounds.names:
                raise ProblemDefinitionError(
                    "robot.limit_policy",
                    f"{joint!r} is not a bounded revolute or prismatic joint of {self.name!r}",
                )
            i = bounds.names.index(joint)
            if not bounds.upper[i] - bounds.lower[i] >= 2 * math.pi:
                raise ProblemDefinitionError(
                    "robot.limit_policy",
                    f"joint {joint!r} cannot wrap: its range "
                    f"[{bounds.lower[i]:g}, {bounds.upper[i]:g}] is shorter than 2 pi",
                )

    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (entries of a step, columns of a Jacobian)."""
        return self.model.nv

    @cached_property
    def is_vector_space(self) -> bool:
        """Whether every joint is a plain coordinate, so that ``integrate(q, v) = q + v``."""
        return self.nq == self.nv and all(
            j.nq == 1 or j.shortname() == "JointModelTranslation" for j in self.model.joints[1:]
        )

    @cached_property
    def has_floating_base(self) -> bool:
        """Whether the root joint is a free flyer."""
        return self.model.njoints > 1 and self.model.joints[1].shortname() == "JointModelFreeFlyer"

    @property
    def mm_per_unit(self) -> float:
        """Millimetres in one length unit of this robot (1 for mm, 1000 for m)."""
        return MM_PER_UNIT[self.length_unit]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, in configuration order."""
        return tuple(self.model.names[1:])

    def frame_id(self, name: str, field_name: str = "frame") -> int:
        """Pinocchio index of frame ``name``; raises :class:`UnknownFrameError` if absent."""
        try:
            return self._frame_ids[name]
        except KeyError:
            offered = ", ".join(self.frames) if self.frames else ", ".join(self._frame_ids)
            raise UnknownFrameError(
                field_name, f"robot {self.name!r} has no frame {name!r} (offered: {offered})"
            ) from None

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower limit of each configuration coordinate; ``-inf`` where there is none."""
        lower = np.array(self.model.lowerPositionLimit, dtype=float)
        lower[lower <= -_NO_LIMIT] = -np.inf
        return lower

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper limit of each configuration coordinate; ``+inf`` where there is none."""
        upper = np.array(self.model.upperPositionLimit, dtype=float)
        upper[upper >= _NO_LIMIT] = np.inf
        return upper

    @cached_property
    def bounds(self) -> JointBounds:
        """The bounded one-coordinate joints and their limit policy."""
        lower, upper = self.lower_limits, self.upper_limits
        rows = [
            (self.model.names[j], joint.idx_q, joint.idx_v)
            for j, joint in enumerate(self.model.joints)
            if j > 0 and joint.nq == joint.nv == 1
            if np.isfinite(lower[joint.idx_q]) or np.isfinite(upper[joint.idx_q])
        ]
        names = tuple(r[0] for r in rows)
        q_index = np.array([r[1] for r in rows], dtype=np.intp)
        return JointBounds(
            names=names,
            q_index=q_index,
            v_index=np.array([r[2] for r in rows], dtype=np.intp),
            lower=lower[q_index],
            upper=upper[q_index],
            wrap=np.array([n in self.wrap_joints for n in names], dtype=bool),
        )

    @property
    def full_turn_joints(self) -> tuple[str, ...]:
        """Bounded revolute joints whose range spans at least 2 pi: the joints that wrap by
        default on the built-in robots (:mod:`ikbench.problems.catalog`)."""
        b = self.bounds
        return tuple(
            name
            for name, lower, upper in zip(b.names, b.lower, b.upper, strict=True)
            if _is_revolute(self.model.joints[self.model.getJointId(name)])
            and upper - lower >= 2 * math.pi
        )

    def limit_fault(self, q: np.ndarray, tol: float = LIMIT_TOLERANCE) -> str:
        """What of ``q`` (a configuration, shape (nq,)) lies outside the joint limits, or ""
        when nothing does: the first joint beyond its limits by more than ``tol`` (rad or
        length unit), its entry, value and limits, and how many joints are; a wrapping
        joint's angle is taken modulo 2 pi into its range first, as the evaluator takes it
        (:func:`~ikbench.problems.evaluation.limit_violation`)."""
        b = self.bounds
        if not b.names:
            return ""
        x = np.asarray(q, dtype=float)[b.q_index]
        if b.wrap.any():
            x[b.wrap] = b.lower[b.wrap] + np.mod(x[b.wrap] - b.lower[b.wrap], 2 * math.pi)
        outside = np.flatnonzero((x < b.lower - tol) | (x > b.upper + tol))
        if not outside.size:
            return ""
        i = int(outside[0])
        more = f" (and {outside.size - 1} more joint(s))" if outside.size > 1 else ""
        return (
            f"entry {int(b.q_index[i])} (joint {b.names[i]!r}) = {float(q[b.q_index[i]]):.6g} is "
            f"outside its limits [{b.lower[i]:.6g}, {b.upper[i]:.6g}]{more}; a start must be "
            "within the limits, which the evaluator holds every answer to"
        )

    @property
    def has_limits(self) -> bool:
        """Whether any joint has a finite position limit."""
        return bool(self.bounds.names)

    @cached_property
    def tangent_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the chart coordinates x (:meth:`configuration`) that keep every clamped
        joint within its limits, shape (nv,); +-inf for wrapping and unbounded joints."""
        lower, upper = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
        b = self.bounds
        keep = ~b.wrap
        lower[b.v_index[keep]], upper[b.v_index[keep]] = b.lower[keep], b.upper[keep]
        return lower, upper

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """The configuration of chart coordinates x (nv,): ``integrate(neutral, x)``, which is
        x itself on a vector space (revolute and prismatic joints have neutral 0)."""
        return x if self.is_vector_space else pin.integrate(self.model, pin.neutral(self.model), x)

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """The chart coordinates of configuration q (inverse of :meth:`configuration`)."""
        return q if self.is_vector_space else pin.difference(self.model, pin.neutral(self.model), q)

    def difference(self, q0: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The step from q0 to q (nv,): ``q - q0`` on a vector space, ``pin.difference`` else."""
        return q - q0 if self.is_vector_space else pin.difference(self.model, q0, q)

    def is_configuration(self, q: np.ndarray, tol: float = 1e-6) -> bool:
        """Whether q is on the configuration manifold (unit (cos, sin) pairs and quaternions)."""
        return self.is_vector_space or bool(pin.isNormalized(self.model, q, tol))

    def step_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on a step dq (nv,) at q that keep every clamped joint within its limits."""
        lower, upper = self.tangent_bounds
        if self.is_vector_space:
            return lower - q, upper - q
        x = self.coordinates(q)
        return lower - x, upper - x

    def definition(self) -> str:
        """What defines the model beyond its name and source, for a problem's hash: joints
        locked off neutral, extra frames, wrapping joints ("" when there are none)."""
        moved = tuple((j, v) for j, v in self.locked_joints if v)
        parts = (moved, self.extra_frames, self.wrap_joints, self.has_floating_base)
        return repr(parts) if any(parts) else ""

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        name: str | None = None,
        frames: Sequence[str] = (),
        length_unit: LengthUnit = "m",
        reach: float | None = None,
        locked_joints: Iterable[str] | Mapping[str, float | None] = (),
        extra_frames: Sequence[ExtraFrame] = (),
        wrap_joints: Sequence[str] = (),
        source: str | None = None,
        floating_base: bool = False,
    ) -> Robot:
        """Load a fixed-base robot from a URDF file (kinematics only, no meshes).

        Args:
            path: URDF file.
            name: Robot name; defaults to the model name in the file.
            frames: Frames to offer as targets (extra frames included).
            length_unit: Unit of the URDF lengths; URDF is metres by convention.
            reach: L for the spring rules, in ``length_unit``; defaults to
                :func:`estimate_reach` over ``frames`` (or all frames).
            locked_joints: Joints to freeze (e.g. gripper fingers): names (at the neutral
                value) or a mapping name -> value (rad or length unit; None: neutral).
            extra_frames: Frames to add, e.g. a tool centre point.
            wrap_joints: Joints that wrap modulo 2 pi instead of clamping.
            source: Recorded as :attr:`source` (default: the path).
            floating_base: Root the model on a free flyer (position and unit quaternion in
                q, six degrees of freedom) instead of fixing it to the world.

        Raises:
            ProblemDefinitionError: the file is missing or not a valid URDF (the message
                names the file and the parser's reason), a locked joint, a frame or an extra
                frame's parent is unknown (the message lists what exists).
        """
        path = Path(path)
        if not path.is_file():
            raise ProblemDefinitionError("robot.urdf", f"no such file: {path}")
        model = parse_urdf(path, floating_base)
        locked = dict(locked_joints) if isinstance(locked_joints, Mapping) else {}
        locked |= {j: None for j in locked_joints if j not in locked}
        model = lock_joints(model, locked)
        for extra in extra_frames:
            add_frame(model, extra.name, extra.parent, extra.translation, extra.rotation)
        names = [f.name for f in model.frames]
        for frame in frames:
            if frame not in names:
                raise UnknownFrameError(
                    "robot.frames",
                    f"{path.name} has no frame {frame!r}; frames: {', '.join(names)}",
                )
        return cls(
            name=name or model.name,
            model=model,
            length_unit=length_unit,
            reach=float(reach if reach is not None else estimate_reach(model, frames)),
            frames=tuple(frames),
            source=source or str(path),
            locked_joints=tuple(locked.items()),
            extra_frames=tuple(extra_frames),
            wrap_joints=tuple(wrap_joints),
        )


_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def _is_revolute(joint: pin.JointModel) -> bool:
    """Whether a one-coordinate joint rotates (revolute, aligned or not)."""
    return joint.shortname() in _REVOLUTE


def estimate_reach(model: pin.Model, frames: Sequence[str] = ()) -> float:
    """Upper bound of the distance from the root to any of ``frames``, in model units.

    Sums, along the kinematic path to each frame, the lengths of the joint placements
    and of the frame placement; returns the largest sum. For a serial arm this is its
    fully stretched length (the paper's L). A name several frames share (a URDF link and
    the joint that carries it, e.g. example-robot-data's Unitree Z1) counts each of them.
    """
    wanted = set(frames)
    best = 0.0
    for frame in model.frames:
        if wanted and frame.name not in wanted:
            continue
        length = norm3(frame.placement.translation)
        joint = frame.parentJoint
        while joint > 0:
            length += norm3(model.jointPlacements[joint].translation)
            joint = model.parents[joint]
        best = max(best, length)
    return best
