"""One result row per solve: the CSV schema shared by the runner and the reports."""

from __future__ import annotations

import math
import platform
from functools import cache
from importlib import metadata
from typing import Any

import numpy as np

from methods.registry import MethodVariant
from problems import Evaluation, Problem, Result

TRACE_FAMILIES = frozenset({"paper"})  # per-iteration traces are kept for these families
MAX_LEVEL_COLUMNS = 8


@cache
def library_versions() -> str:
    """``name=version`` of the libraries that determine the numbers, ';'-joined."""
    names = ("ikbench", "pin", "numpy", "scipy", "mujoco", "mink", "qpsolvers", "daqp")
    parts = []
    for name in names:
        try:
            parts.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            continue
    parts.append(f"python={platform.python_version()}")
    return ";".join(parts)


def format_vector(values: np.ndarray, digits: int = 12) -> str:
    """Space-separated floats, round-trippable to ``digits`` significant digits."""
    return " ".join(f"{v:.{digits}g}" for v in np.asarray(values, dtype=float).ravel())


def parse_vector(text: Any) -> np.ndarray:
    """Inverse of :func:`format_vector` (empty or NaN gives an empty array)."""
    if not isinstance(text, str) or not text.strip():
        return np.zeros(0)
    return np.array([float(v) for v in text.split()])


def build_row(
    problem: Problem,
    variant: MethodVariant,
    result: Result,
    evaluation: Evaluation,
    wall_time_s: float,
    status: str,
    suite: str = "",
) -> dict[str, Any]:
    """The CSV row of one solve. Lengths are converted to mm, angles to degrees."""
    mm = problem.robot.mm_per_unit
    target_level = np.array([t.level for t in problem.targets])
    iterations = int(result.iterations)
    row: dict[str, Any] = {
        "problem_id": problem.id,
        "problem_hash": problem.content_hash(),
        "suite": suite or problem.family,
        "family": problem.family,
        "robot": problem.robot.name,
        "dof": problem.robot.nq,
        "length_unit": problem.robot.length_unit,
        "n_levels": problem.n_levels,
        "n_targets": len(problem.targets),
        "tags": " ".join(problem.tags),
        "seed": problem.seed if problem.seed is not None else "",
        "stopping_rule": problem.stopping.describe(problem.robot.length_unit),
        "max_iter": problem.max_iter,
        "method": variant.name,
        "method_label": variant.label,
        "params": variant.params_string,
        "status": status,
        "method_status": str(result.status),
        "verified": bool(evaluation.converged),
        "message": result.message,
        "iterations": iterations,
        "wall_time_s": wall_time_s,
        "time_per_iter_s": wall_time_s / iterations if iterations > 0 else math.nan,
        "limit_violation": evaluation.limit_violation,
        "q_dist_rad": evaluation.q_distance,
    }
    for level in range(problem.n_levels):
        row[f"energy_l{level}"] = float(evaluation.level_energy[level])
        row[f"pos_err_mm_l{level}"] = (
            evaluation.level_max(evaluation.target_position_error, target_level, level) * mm
        )
        row[f"rot_err_deg_l{level}"] = evaluation.level_max(
            evaluation.target_orientation_error_deg, target_level, level
        )
        reference = (problem.reference_level_energy or (None,) * problem.n_levels)[level]
        row[f"energy_ref_l{level}"] = math.nan if reference is None else float(reference)
        row[f"energy_gap_l{level}"] = (
            math.nan if reference is None else float(evaluation.level_energy[level]) - reference
        )
    for i, target in enumerate(problem.targets):
        row[f"t{i}_frame"] = target.frame
        row[f"t{i}_target_mm"] = format_vector(np.asarray(target.position) * mm)
        row[f"t{i}_level"] = target.level
        row[f"t{i}_pos_err_mm"] = float(evaluation.target_position_error[i]) * mm
        row[f"t{i}_rot_err_deg"] = (
            float(evaluation.target_orientation_error_deg[i])
            if target.has_orientation
            else math.nan
        )
    row["q0_rad"] = format_vector(problem.q0)
    row["q_final_rad"] = format_vector(result.q)
    if problem.family in TRACE_FAMILIES and result.level_energy_trace.size:
        for level in range(problem.n_levels):
            row[f"trace_energy_l{level}"] = format_vector(result.level_energy_trace[:, level], 6)
    row["versions"] = library_versions()
    return row
