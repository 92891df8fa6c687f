"""The stopping rule shared by every method and by the common evaluator."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ikbench.problems.exceptions import ProblemDefinitionError

POSITION_TOL_MM = 0.1  # the tolerance rule: every target within 0.1 mm ...
ORIENTATION_TOL_DEG = 0.01  # ... and 0.01 deg
# TRAC-IK's success test (its README's benchmark): every component of the pose error within
# 1e-5, in metres and rad.
TRACIK_AXIS_TOL = 1e-5


@dataclass(frozen=True)
class StoppingRule:
    """When a solve counts as converged.

    Every criterion that is not ``None`` must hold on every level in ``levels``. The paper's
    rule (Section 6.1) is ``StoppingRule(energy_tol=0.1, levels=(0,))``: V1 < 0.1, where V1
    is Eq. 20 restricted to the highest level with the unscaled springs.

    Attributes:
        energy_tol: Upper bound (strict) on each level's spring energy, in the problem's
            energy unit (spring constant x squared length unit).
        position_tol: Upper bound (inclusive) on every target position error of the levels,
            in the robot's length unit.
        orientation_tol_deg: Upper bound (inclusive) on every target orientation error of the
            levels, in degrees.
        levels: Priority levels the rule applies to (0 = highest).
    """

    energy_tol: float | None = None
    position_tol: float | None = None
    orientation_tol_deg: float | None = None
    levels: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        for name in ("energy_tol", "position_tol", "orientation_tol_deg"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ProblemDefinitionError(f"stopping.{name}", f"must be positive, got {value}")
        if (
            self.energy_tol is None
            and self.position_tol is None
            and self.orientation_tol_deg is None
        ):
            raise ProblemDefinitionError("stopping", "at least one tolerance must be set")
        if not self.levels or any(level < 0 for level in self.levels):
            raise ProblemDefinitionError(
                "stopping.levels", f"must be levels >= 0, got {self.levels}"
            )
        object.__setattr__(self, "levels", tuple(int(level) for level in self.levels))

    @classmethod
    def tolerances(cls, mm_per_unit: float, levels: Iterable[int] = (0,)) -> StoppingRule:
        """0.1 mm (in a length unit of ``mm_per_unit`` millimetres) and 0.01 deg on every
        target of ``levels``."""
        return cls(
            position_tol=POSITION_TOL_MM / mm_per_unit,
            orientation_tol_deg=ORIENTATION_TOL_DEG,
            levels=tuple(levels),
        )

    @classmethod
    def tracik(cls, mm_per_unit: float, levels: Iterable[int] = (0,)) -> StoppingRule:
        """TRAC-IK's 1e-5 m and 1e-5 rad, on the error norms: a rule at least as strict as
        TRAC-IK's own per-component test, for the targets of ``levels``."""
        return cls(
            position_tol=TRACIK_AXIS_TOL * 1000.0 / mm_per_unit,
            orientation_tol_deg=math.degrees(TRACIK_AXIS_TOL),
            levels=tuple(levels),
        )

    @property
    def orientation_tol_rad(self) -> float | None:
        """Orientation tolerance in rad."""
        return None if self.orientation_tol_deg is None else math.radians(self.orientation_tol_deg)

    @property
    def needs_target_errors(self) -> bool:
        """Whether the rule looks at per-target errors (not only at level energies)."""
        return self.position_tol is not None or self.orientation_tol_deg is not None

    def is_met(
        self,
        level_energy: np.ndarray,
        position_error: np.ndarray | None = None,
        orientation_error_rad: np.ndarray | None = None,
    ) -> bool:
        """Evaluate the rule.

        Args:
            level_energy: Spring energy of each level, unscaled springs, shape (n_levels,).
            position_error: Position error norm of each target on the rule's levels, length
                unit; needed when ``position_tol`` is set.
            orientation_error_rad: Orientation error angle of the same targets, rad (0 for
                position-only targets); needed when ``orientation_tol_deg`` is set.
        """
        if self.energy_tol is not None:
            for level in self.levels:
                if not level_energy[level] < self.energy_tol:
                    return False
        if self.position_tol is not None:
            if position_error is None:
                raise ValueError("is_met: position_error is needed for a position tolerance")
            if not bool(np.all(position_error <= self.position_tol)):
                return False
        tol = self.orientation_tol_rad
        if tol is None:
            return True
        if orientation_error_rad is None:
            raise ValueError("is_met: orientation_error_rad is needed for an orientation tolerance")
        return bool(np.all(orientation_error_rad <= tol))

    def describe(self, length_unit: str | None = None) -> str:
        """Stable one-line description, e.g. ``V[0]<0.1`` or ``pos[0,1]<=0.0001m & ...``.

        Args:
            length_unit: Appended to the position tolerance when given (result rows pass the
                robot's unit; the problem hash uses the form without it).
        """
        levels = ",".join(str(level) for level in self.levels)
        parts = []
        if self.energy_tol is not None:
            parts.append(f"V[{levels}]<{self.energy_tol:g}")
        if self.position_tol is not None:
            parts.append(f"pos[{levels}]<={self.position_tol:g}{length_unit or ''}")
        if self.orientation_tol_deg is not None:
            parts.append(f"rot[{levels}]<={self.orientation_tol_deg:g}deg")
        return " & ".join(parts)
