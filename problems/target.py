"""Targets: a desired pose for one frame, its virtual springs and its priority level."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ikbench.problems.exceptions import ProblemDefinitionError

ORTHONORMAL_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Target:
    """A desired position (and optionally orientation) of one robot frame.

    The error vector of Eq. 2 is ``e = [p_d - p(q); phi(R_d R(q)^T)]`` in the world frame,
    position in the robot's length unit and orientation as an angle-axis vector in rad.
    Its spring matrix (Eq. 6-7) is ``K = diag(kf I3, km I3)``.

    Attributes:
        frame: Name of the robot frame the target acts on.
        position: Desired position ``p_d`` in the world frame, shape (3,), length unit.
        rotation: Desired rotation ``R_d`` (3x3, orthonormal, det +1), or ``None`` for a
            position-only target (then ``km`` must be 0 and only 3 error rows exist).
        kf: Tension spring constant K_f, energy per squared length unit.
        km: Torsion spring constant K_m, energy per squared radian: required for a target
            with a rotation (0.0 only on purpose: nothing then pulls the orientation that
            the default stopping rule checks); 0.0 for a position-only target, its default.
        level: Priority level, 0 = highest. Levels must be contiguous from 0 in a problem.
        name: Optional label used in reports.

    The arrays are read-only copies of those given (a target does not change after it is
    made; to move a target, make a new one).
    """

    frame: str
    position: np.ndarray
    rotation: np.ndarray | None = None
    kf: float = 1.0
    km: float = math.nan  # not given: 0.0 for a position-only target, refused with a rotation
    level: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        self.validate("target")

    def validate(self, where: str) -> None:
        """Check every field; raise :class:`ProblemDefinitionError` naming ``where.field``."""
        if not isinstance(self.frame, str) or not self.frame:
            raise ProblemDefinitionError(f"{where}.frame", "must be a non-empty frame name")
        position = _frozen_array(self.position)
        if position.shape != (3,):
            raise ProblemDefinitionError(
                f"{where}.position", f"must have 3 components, got shape {position.shape}"
            )
        if not np.all(np.isfinite(position)):
            raise ProblemDefinitionError(f"{where}.position", f"must be finite, got {position}")
        object.__setattr__(self, "position", position)
        if self.rotation is not None:
            rotation = _frozen_array(self.rotation)
            if rotation.shape != (3, 3):
                raise ProblemDefinitionError(
                    f"{where}.rotation", f"must be 3x3, got shape {rotation.shape}"
                )
            fault = rotation_fault(rotation)
            if fault:
                raise ProblemDefinitionError(f"{where}.rotation", fault)
            object.__setattr__(self, "rotation", rotation)
        for name in ("kf", "km"):
            value = getattr(self, name)
            if name == "km" and isinstance(value, float) and math.isnan(value):  # not given
                if self.rotation is not None:
                    raise ProblemDefinitionError(
                        f"{where}.km",
                        "required for a target with a rotation, got none or NaN (the torsion "
                        "spring K_m, energy per squared rad, a finite number >= 0; km=0.0 for "
                        "none)",
                    )
                value = 0.0
            if not (isinstance(value, int | float | np.floating) and np.isfinite(value)):
                raise ProblemDefinitionError(
                    f"{where}.{name}", f"must be a finite number, got {value!r}"
                )
            if value < 0:
                raise ProblemDefinitionError(f"{where}.{name}", f"must be >= 0, got {value}")
            object.__setattr__(self, name, float(value))
        if self.rotation is None and self.km != 0.0:
            raise ProblemDefinitionError(
                f"{where}.km", "a position-only target (rotation=None) must have km = 0"
            )
        if isinstance(self.level, bool) or not isinstance(self.level, int | np.integer):
            raise ProblemDefinitionError(
                f"{where}.level", f"must be an integer, got {self.level!r}"
            )
        if self.level < 0:
            raise ProblemDefinitionError(f"{where}.level", f"must be >= 0, got {self.level}")
        object.__setattr__(self, "level", int(self.level))

    @property
    def has_orientation(self) -> bool:
        """Whether the target constrains orientation (6 error rows instead of 3)."""
        return self.rotation is not None

    @property
    def n_rows(self) -> int:
        """Number of rows of this target's error vector and Jacobian."""
        return 6 if self.rotation is not None else 3


def all_finite(values: list[float]) -> bool:
    """Whether every one of ``values`` is finite: their sum is (a NaN or an infinity makes it
    NaN or infinite), or, when the sum overflows, each is."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def rotation_fault(rotation: np.ndarray) -> str:
    """What is wrong with ``rotation`` (a 3 x 3 float array) as a rotation matrix: not finite,
    or not orthonormal within :data:`ORTHONORMAL_TOL` (largest entry of ``|R R^T - I|``), or
    det < 0; empty if nothing (in Python floats: a few microseconds, for a solver's query)."""
    values = rotation.ravel().tolist()
    if not all_finite(values):
        return "must be finite"
    a, b, c, d, e, f, g, h, i = values
    deviation = max(
        abs(a * a + b * b + c * c - 1.0),
        abs(d * d + e * e + f * f - 1.0),
        abs(g * g + h * h + i * i - 1.0),
        abs(a * d + b * e + c * f),
        abs(a * g + b * h + c * i),
        abs(d * g + e * h + f * i),
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if deviation > ORTHONORMAL_TOL or det < 0:
        return (
            f"must be a rotation matrix (orthonormal, det +1); |R R^T - I| = {deviation:.2e}, "
            f"det = {det:.3f}"
        )
    return ""


def _frozen_array(value: object) -> np.ndarray:
    """A read-only float copy of ``value``: a target is immutable (its query values are
    cached by identity, :func:`ikbench.problems.kinematics.query_values`), so changing its
    arrays in place raises instead of leaving a stale copy; the caller's array is untouched."""
    array = np.array(value, dtype=float)
    array.flags.writeable = False
    return array
