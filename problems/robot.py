"""Robots: a Pinocchio model, its length unit and the frames targets may name."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ikbench.problems.exceptions import ProblemDefinitionError, UnknownFrameError

LengthUnit = Literal["mm", "m"]
MM_PER_UNIT: dict[str, float] = {"mm": 1.0, "m": 1000.0}

# Pinocchio stores "no limit" as +-DBL_MAX; anything this large is treated as unlimited.
_NO_LIMIT = 1e300


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base kinematic chain or tree.

    Attributes:
        name: Short identifier, e.g. ``paper9`` or ``panda``.
        model: Pinocchio model. Only joints with ``nq == nv`` (revolute, prismatic) are
            supported, so that a configuration update is ``q + dq``.
        length_unit: Unit of every length in the model and in the targets, ``"mm"`` or ``"m"``.
        reach: Characteristic length L of the robot (the paper's total length), in
            ``length_unit``. Used by the spring rules of Eq. 36-38.
        frames: Frame names that targets may refer to (all model frames are accepted; this
            tuple lists the ones worth offering, e.g. end effectors).
        source: Where the model came from (``"code:paper9"`` or a URDF path).
    """

    name: str
    model: pin.Model
    length_unit: LengthUnit
    reach: float
    frames: tuple[str, ...] = ()
    source: str = "code"
    _frame_ids: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.length_unit not in MM_PER_UNIT:
            raise ProblemDefinitionError(
                "robot.length_unit", f"must be 'mm' or 'm', got {self.length_unit!r}"
            )
        if self.model.nq != self.model.nv:
            raise ProblemDefinitionError(
                "robot.model",
                f"{self.name}: nq={self.model.nq} != nv={self.model.nv}; only revolute and "
                "prismatic joints are supported (lock or replace continuous/free joints)",
            )
        if not (np.isfinite(self.reach) and self.reach > 0):
            raise ProblemDefinitionError(
                "robot.reach", f"must be a positive length, got {self.reach}"
            )
        ids = {f.name: i for i, f in enumerate(self.model.frames)}
        self._frame_ids.update(ids)
        for name in self.frames:
            self.frame_id(name)

    @property
    def nq(self) -> int:
        """Number of joint coordinates."""
        return self.model.nq

    @property
    def mm_per_unit(self) -> float:
        """Millimetres in one length unit of this robot (1 for mm, 1000 for m)."""
        return MM_PER_UNIT[self.length_unit]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints, in configuration order."""
        return tuple(self.model.names[1:])

    def frame_id(self, name: str, field_name: str = "frame") -> int:
        """Pinocchio index of frame ``name``; raises :class:`UnknownFrameError` if absent."""
        try:
            return self._frame_ids[name]
        except KeyError:
            offered = ", ".join(self.frames) if self.frames else "see robot.model.frames"
            raise UnknownFrameError(
                field_name, f"robot {self.name!r} has no frame {name!r} (offered: {offered})"
            ) from None

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits in rad or length unit; ``-inf`` where the joint has none."""
        lower = np.array(self.model.lowerPositionLimit, dtype=float)
        lower[lower <= -_NO_LIMIT] = -np.inf
        return lower

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits in rad or length unit; ``+inf`` where the joint has none."""
        upper = np.array(self.model.upperPositionLimit, dtype=float)
        upper[upper >= _NO_LIMIT] = np.inf
        return upper

    @property
    def has_limits(self) -> bool:
        """Whether any joint has a finite position limit."""
        return bool(np.isfinite(self.lower_limits).any() or np.isfinite(self.upper_limits).any())

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        name: str | None = None,
        frames: Sequence[str] = (),
        length_unit: LengthUnit = "m",
        reach: float | None = None,
        locked_joints: Iterable[str] = (),
        source: str | None = None,
    ) -> Robot:
        """Load a fixed-base robot from a URDF file (kinematics only, no meshes).

        Args:
            path: URDF file.
            name: Robot name; defaults to the model name in the file.
            frames: Frames to offer as targets.
            length_unit: Unit of the URDF lengths; URDF is metres by convention.
            reach: L for the spring rules, in ``length_unit``; defaults to
                :func:`estimate_reach` over ``frames`` (or all frames).
            locked_joints: Joints to freeze at their neutral value (e.g. gripper fingers).
            source: Recorded as :attr:`source` (default: the path).
        """
        path = Path(path)
        if not path.is_file():
            raise ProblemDefinitionError("robot.urdf", f"no such file: {path}")
        model = pin.buildModelFromUrdf(str(path))
        locked = list(locked_joints)
        if locked:
            missing = [j for j in locked if not model.existJointName(j)]
            if missing:
                raise ProblemDefinitionError("robot.locked_joints", f"unknown joints {missing}")
            ids = [model.getJointId(j) for j in locked]
            model = pin.buildReducedModel(model, ids, pin.neutral(model))
        if reach is None:
            reach = estimate_reach(model, frames)
        return cls(
            name=name or model.name,
            model=model,
            length_unit=length_unit,
            reach=float(reach),
            frames=tuple(frames),
            source=source or str(path),
        )


def estimate_reach(model: pin.Model, frames: Sequence[str] = ()) -> float:
    """Upper bound of the distance from the root to any of ``frames``, in model units.

    Sums, along the kinematic path to each frame, the lengths of the joint placements
    and of the frame placement; returns the largest sum. For a serial arm this is its
    fully stretched length (the paper's L).
    """
    names = list(frames) or [f.name for f in model.frames]
    best = 0.0
    for name in names:
        frame = model.frames[model.getFrameId(name)]
        length = float(np.linalg.norm(frame.placement.translation))
        joint = frame.parentJoint
        while joint > 0:
            length += float(np.linalg.norm(model.jointPlacements[joint].translation))
            joint = model.parents[joint]
        best = max(best, length)
    return best
