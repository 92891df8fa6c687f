"""The problem file format, version 1: pydantic models of a YAML/JSON problem set.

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
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ikbench.problems.target import ORTHONORMAL_TOL

FORMAT_NAME = "ikbench-problems"
FORMAT_VERSION = 1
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


class RobotSpec(_Strict):
    """A built-in robot (``name``) or a URDF file (``urdf``, relative to the problem file)."""

    name: str | None = None
    urdf: str | None = None
    length_unit: Literal["mm", "m"] | None = None
    frames: list[str] = Field(default_factory=list)
    locked_joints: list[str] = Field(default_factory=list)
    reach: Positive | None = None

    @model_validator(mode="after")
    def _name_or_urdf(self) -> RobotSpec:
        if self.name is None and self.urdf is None:
            raise ValueError("give a built-in robot 'name' or a 'urdf' path")
        if self.urdf is None and (self.frames or self.locked_joints or self.reach is not None):
            raise ValueError("frames, locked_joints and reach are only for a 'urdf' robot")
        return self


class TargetSpec(_Strict):
    """One target; ``rotation`` (3x3) or ``quaternion`` [x, y, z, w], or neither (position only)."""

    frame: str = Field(min_length=1)
    level: Level
    position: Vector3
    rotation: Matrix3 | None = None
    quaternion: Vector4 | None = None
    kf: NonNegative | None = None
    km: NonNegative | None = None
    name: str = ""

    @field_validator("rotation")
    @classmethod
    def _orthonormal(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None:
            matrix = np.array(value)
            deviation = float(np.max(np.abs(matrix @ matrix.T - np.eye(3))))
            if deviation > ORTHONORMAL_TOL or np.linalg.det(matrix) < 0:
                raise ValueError(
                    f"not a rotation matrix (orthonormal, det +1): |R R^T - I| = "
                    f"{deviation:.2e}, det = {np.linalg.det(matrix):.3f}"
                )
        return value

    @field_validator("quaternion")
    @classmethod
    def _unit(cls, value: list[float] | None) -> list[float] | None:
        if value is not None:
            norm = math.sqrt(sum(v * v for v in value))
            if abs(norm - 1.0) > QUATERNION_NORM_TOL:
                raise ValueError(f"quaternion [x, y, z, w] must have norm 1, got {norm:.6g}")
        return value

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
    """A problem set: ``format: ikbench-problems``, ``version: 1``, ``problems: [...]``."""

    format: Literal["ikbench-problems"]
    version: Literal[1]
    problems: list[ProblemSpec] = Field(min_length=1)
