"""Time per iteration of a method against the floor set by Pinocchio itself.

The floor is what any method must pay per iteration on a problem: forward kinematics and
joint Jacobians (``computeJointJacobians``), then the placement and the world-aligned
Jacobian of every target frame, for the same robot and q, in the same process.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pinocchio as pin

from methods.registry import MethodVariant
from problems import Problem, paper_problems

SPEED_PROBLEM_ID = "paper/singular"  # runs the full 1000 iterations: setup is amortized


@dataclass(frozen=True)
class SpeedFigure:
    """Per-iteration timing of one method on one problem (best of the repeats)."""

    method: str
    problem_id: str
    iterations: int
    time_per_iter_s: float
    floor_per_iter_s: float

    @property
    def ratio(self) -> float:
        """Time per iteration / floor."""
        return self.time_per_iter_s / self.floor_per_iter_s


def floor_time_per_iteration(problem: Problem, q: np.ndarray, repeat: int = 2000) -> float:
    """Seconds for one Pinocchio FK + joint Jacobians + every target's frame Jacobian at q."""
    model = problem.robot.model
    data = model.createData()
    frame_ids = [problem.robot.frame_id(t.frame) for t in problem.targets]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    q = np.asarray(q, dtype=float)
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeat):
            pin.computeJointJacobians(model, data, q)
            for fid in frame_ids:
                pin.updateFramePlacement(model, data, fid)
                pin.getFrameJacobian(model, data, fid, lwa)
        best = min(best, (time.perf_counter() - start) / repeat)
    return best


def method_time_per_iteration(
    problem: Problem, variant: MethodVariant, repeat: int = 5
) -> tuple[float, int, np.ndarray]:
    """Best solve time / evaluated iterates, the iteration count and the final q."""
    best, iterations, q = np.inf, 0, problem.q0
    for _ in range(repeat):
        method = variant.create()
        start = time.perf_counter()
        result = method.solve(problem)
        elapsed = time.perf_counter() - start
        iterations, q = result.iterations, result.q
        best = min(best, elapsed / (result.iterations + 1))
    return best, iterations, q


def measure_speed(
    variants: Sequence[MethodVariant], problem: Problem | None = None, repeat: int = 5
) -> list[SpeedFigure]:
    """Per-iteration time of each variant and the floor, on the same problem and q."""
    problem = problem or next(p for p in paper_problems() if p.id == SPEED_PROBLEM_ID)
    figures = []
    for variant in variants:
        per_iter, iterations, q = method_time_per_iteration(problem, variant, repeat)
        floor = floor_time_per_iteration(problem, q)
        figures.append(SpeedFigure(variant.label, problem.id, iterations, per_iter, floor))
    return figures


def format_speed_table(figures: Sequence[SpeedFigure]) -> str:
    """One line per method: time per iteration, floor and their ratio."""
    frame = pd.DataFrame(
        {
            "method": [f.method for f in figures],
            "problem": [f.problem_id for f in figures],
            "iterations": [f.iterations for f in figures],
            "time_per_iter_us": [f.time_per_iter_s * 1e6 for f in figures],
            "floor_per_iter_us": [f.floor_per_iter_s * 1e6 for f in figures],
            "ratio": [f.ratio for f in figures],
        }
    )
    return frame.to_string(index=False, float_format=lambda v: f"{v:.2f}")
