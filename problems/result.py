"""What a method returns, and what the common evaluator says about it."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ikbench.problems.evaluation import Evaluation


class Status(StrEnum):
    """Why a solve ended.

    A method reports ``CONVERGED`` when the problem's stopping rule held on its own
    iterate, but the harness overrides the status with the common evaluator's verdict.
    """

    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    DIVERGED = "diverged"
    ERROR = "error"
    TIMEOUT = "timeout"
    UNVERIFIED = "unverified"  # the method claimed convergence; the evaluator disagreed
    NOT_APPLICABLE = "not_applicable"  # outside the method's declared capabilities: not run


@dataclass
class Result:
    """Outcome of one solve.

    Attributes:
        q: Final configuration, shape (nq,).
        status: Termination reason reported by the method.
        iterations: Number of configuration updates applied.
        level_energy_trace: Unscaled spring energy of each level at q_0 ... q_iterations,
            shape (iterations + 1, n_levels), problem energy unit. The total energy V of
            Eq. 20 is the row sum.
        message: Human-readable detail (the exception text for ``ERROR``).
        info: Method-specific values worth reporting (e.g. the final zeta).
        wall_time_s: Wall time of ``solve`` in seconds, set by the harness.
        evaluation: Set by the harness: the common evaluator's verdict and final errors
            per target (position in the robot's length unit, orientation in degrees) and
            per level (energy).
    """

    q: np.ndarray
    status: Status
    iterations: int
    level_energy_trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = float("nan")
    evaluation: Evaluation | None = None

    @property
    def energy_trace(self) -> np.ndarray:
        """Total spring energy V_k (Eq. 20) at each evaluated configuration."""
        return self.level_energy_trace.sum(axis=1)
