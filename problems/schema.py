"""The problem file format, version 2: pydantic models of a YAML/JSON problem set.

Version 2 adds to the robot: ``extra_frames`` (frames fixed to existing ones, e.g. a tool
centre point), ``locked_joints`` as a mapping to the value a joint is frozen at, and
``limit_policy`` (``clamp`` or ``wrap`` per joint). Version 1 files still load; a version-1
file that uses a version-2 field is refused, naming the field.


Units: lengths (``position``, ``robot.reach``, ``stopping.position_tol``) are in the
robot's ``length_unit`` (``mm`` or ``m``); angles and ``q0`` in rad (or length unit for a
prismatic joint); ``stopping.orientation_tol_deg`` in degrees; spring constants ``kf`` in
energy per squared length unit, ``km`` in energy per squared rad; ``damping`` and
energies in the problem's energy unit. Quaternions are ``[x, y, z, w]`` (Hamilton, scalar
last, as Pinocchio/Eigen ``coeffs()``); rotations map the target frame to world. See
docs/problems.md for the field table and an example.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from ikbench.problems.target import rotation_fault

FORMAT_NAME = "ikbench-problems"
FORMAT_VERSION = 2
VERSION_2_ROBOT_FIELDS = ("extra_frames", "limit_policy")
QUATERNION_NORM_TOL = 1e-6

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Level = Annotated[int, Field(ge=0, strict=True)]
Vector3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
Vector4 = Annotated[list[Finite], Field(min_length=4, max_length=4)]
Matrix3 = Annotated[list[Vector3], Field(min_length=3, max_length=3)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _check_rotation(value: list[list[float]]) -> list[list[float]]:
    fault = rotation_fault(np.array(value, dtype=float))  # the check of a Target
    if fault:
        raise ValueError(fault)
    return value


def _check_quaternion(value: list[float]) -> list[float]:
    norm = math.sqrt(sum(v * v for v in value))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise ValueError(f"quaternion [x, y, z, w] must have norm 1, got {norm:.6g}")
    return value


Rotation = Annotated[Matrix3, AfterValidator(_check_rotation)]
UnitQuaternion = Annotated[Vector4, AfterValidator(_check_quaternion)]


class ExtraFrameSpec(_Strict):
    """A frame fixed to an existing frame: ``translation`` in the parent frame (length unit),
    ``rotation`` (3x3, new frame to parent) or ``quaternion`` [x, y, z, w], or neither."""

    name: str = Field(min_length=1)
    parent: str = Field(min_length=1)
    translation: Vector3
    rotation: Rotation | None = None
    quaternion: UnitQuaternion | None = None

    @model_validator(mode="after")
    def _one_orientation(self) -> ExtraFrameSpec:
        if self.rotation is not None and self.quaternion is not None:
            raise ValueError("give 'rotation' or 'quaternion', not both")
        return self


class RobotSpec(_Strict):
    """A built-in robot (``name``) or a URDF file (``urdf``, relative to the problem file)."""

    name: str | None = None
    urdf: str | None = None
    length_unit: Literal["mm", "m"] | None = None
    frames: list[str] = Field(default_factory=list)
    locked_joints: list[str] | dict[str, Finite | None] = Field(default_factory=list)
    reach: Positive | None = None
    extra_frames: list[ExtraFrameSpec] = Field(default_factory=list)
    limit_policy: dict[str, Literal["clamp", "wrap"]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _name_or_urdf(self) -> RobotSpec:
        if self.name is None and self.urdf is None:
            raise ValueError("give a built-in robot 'name' or a 'urdf' path")
        urdf_only = self.frames or self.locked_joints or self.reach is not None or self.extra_frames
        if self.urdf is None and urdf_only:
            raise ValueError(
                "frames, locked_joints, extra_frames and reach are only for a 'urdf' robot"
            )
        return self

    def version_2_fields(self) -> list[str]:
        """The version-2 fields this robot uses."""
        used = [f for f in VERSION_2_ROBOT_FIELDS if getattr(self, f)]
        return used + (["locked_joints"] if isinstance(self.locked_joints, dict) else [])


class TargetSpec(_Strict):
    """One target; ``rotation`` (3x3) or ``quaternion`` [x, y, z, w], or neither (position only)."""

    frame: str = Field(min_length=1)
    level: Level
    position: Vector3
    rotation: Rotation | None = None
    quaternion: UnitQuaternion | None = None
    kf: NonNegative | None = None
    km: NonNegative | None = None
    name: str = ""

    @model_validator(mode="after")
    def _one_orientation(self) -> TargetSpec:
        if self.rotation is not None and self.quaternion is not None:
            raise ValueError("give 'rotation' or 'quaternion', not both")
        return self

    @property
    def has_orientation(self) -> bool:
        """Whether the target constrains orientation."""
        return self.rotation is not None or self.quaternion is not None


class StoppingSpec(_Strict):
    """:class:`problems.StoppingRule` fields (position_tol in the robot's length unit)."""

    energy_tol: Positive | None = None
    position_tol: Positive | None = None
    orientation_tol_deg: Positive | None = None
    levels: list[Level] = Field(min_length=1)


class ProblemSpec(_Strict):
    """One problem. ``springs: paper`` fills kf/km by Eq. 36-37 and damping by Eq. 38."""

    id: str = Field(min_length=1)
    robot: RobotSpec
    targets: list[TargetSpec] = Field(min_length=1)
    q0: list[Finite]
    springs: Literal["explicit", "paper"] = "explicit"
    stopping: StoppingSpec
    max_iter: Annotated[int, Field(ge=0, strict=True)] = 1000
    damping: Positive | None = None
    family: str = ""
    tags: list[str] = Field(default_factory=list)
    seed: int | None = None
    description: str = ""
    reference_level_energy: list[NonNegative | None] | None = None

    @field_validator("targets")
    @classmethod
    def _contiguous_levels(cls, targets: list[TargetSpec]) -> list[TargetSpec]:
        levels = sorted({t.level for t in targets})
        if levels != list(range(len(levels))):
            raise ValueError(f"target levels must be contiguous from 0, got {levels}")
        return targets

    @model_validator(mode="after")
    def _springs(self) -> ProblemSpec:
        for i, target in enumerate(self.targets):
            if self.springs == "paper" and (target.kf is not None or target.km is not None):
                raise ValueError(
                    f"targets[{i}]: springs is 'paper' (Eq. 36-37); remove kf/km or set "
                    "springs: explicit"
                )
            if self.springs == "explicit" and target.kf is None:
                raise ValueError(f"targets[{i}].kf: required when springs is 'explicit'")
            if self.springs == "explicit" and target.has_orientation and target.km is None:
                raise ValueError(f"targets[{i}].km: required for a target with orientation")
        return self


class ProblemFile(_Strict):
    """A problem set: ``format: ikbench-problems``, ``version: 1 | 2``, ``problems: [...]``."""

    format: Literal["ikbench-problems"]
    version: Literal[1, 2]
    problems: list[ProblemSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _fields_of_the_version(self) -> ProblemFile:
        for i, problem in enumerate(self.problems):
            newer = problem.robot.version_2_fields() if self.version == 1 else []
            if newer:
                raise ValueError(
                    f"problems[{i}].robot.{newer[0]}: needs 'version: 2' (this file says 1)"
                )
        return self
