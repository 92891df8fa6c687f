"""The result row of one solve (the columns declared in :mod:`ikbench.bench.schema`).

Vectors are numpy arrays and lists are tuples: they become text only where a file is
written (:mod:`ikbench.bench.results`). A vector is rounded to its column's significant
digits here, in the worker, so that the row in memory is the row either file gives back
(the reference pass polishes exactly the final configurations results.csv records).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.bench import schema
from ikbench.bench.results import ENV_COLUMN, ENVIRONMENT, PARAM_PREFIX, environment_id, significant
from ikbench.bench.run.job import Job
from ikbench.bench.run.metadata import environment
from ikbench.methods import UnknownMethodError, get_method_class
from ikbench.methods.framework.prepared import solver_split
from ikbench.problems import Evaluation, Problem, Result
from ikbench.problems.best_known import KNOWN_SOURCE
from ikbench.problems.stopping import ORIENTATION_TOL_DEG, POSITION_TOL_MM, TRACIK_AXIS_TOL


def _nan_if_none(value: float | None, scale: float = 1.0) -> float:
    return math.nan if value is None else float(value) * scale


def posture_points(problem: Problem, q: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """World positions (robot length unit) of every joint origin, then of every target's
    frame, at ``q``, and the index of each point's parent joint (-1 for the root)."""
    model = problem.robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    fids = [problem.robot.frame_id(t.frame) for t in problem.targets]
    points = [data.oMi[j].translation for j in range(model.njoints)]
    points += [data.oMf[f].translation for f in fids]
    parents = [-1, *model.parents[1:], *(model.frames[f].parentJoint for f in fids)]
    return np.array(points), parents


def vector(name: str, values: Any) -> np.ndarray:
    """``values`` as column ``name`` holds them: floats to its significant digits."""
    column = schema.column_of(name)
    return significant(values, column.digits if column else 12)


def _traces(job: Job, result: Result) -> dict[str, Any]:
    """Per-iteration level energies and the initial and final postures (mm)."""
    problem, mm = job.problem, job.problem.robot.mm_per_unit
    row: dict[str, Any] = {}
    q_final = np.asarray(result.q, dtype=float)
    if np.all(np.isfinite(q_final)):
        initial, parents = posture_points(problem, np.asarray(job.problem_for_start.q0))
        row["posture_parents"] = np.array(parents, dtype=int)
        row["posture_q0_mm"] = vector("posture_q0_mm", initial * mm)
        final = posture_points(problem, q_final)[0] * mm
        row["posture_final_mm"] = vector("posture_final_mm", final)
    if result.level_energy_trace.size:
        for level in range(problem.n_levels):
            name = f"trace_energy_l{level}"
            row[name] = vector(name, result.level_energy_trace[:, level])
    return row


def tolerance_checks(problem: Problem, evaluation: Evaluation) -> dict[str, bool]:
    """Whether every target of the stopping rule's levels is within ikbench's tolerance
    (0.1 mm, 0.01 deg) and within TRAC-IK's (1e-5 m and rad on every error component)."""
    levels = set(problem.stopping.levels)
    on_rule = np.array([t.level in levels for t in problem.targets], dtype=bool)
    mm = problem.robot.mm_per_unit
    position, angle = (
        evaluation.target_position_error[on_rule],
        evaluation.target_orientation_error_deg[on_rule],
    )
    position_axis = evaluation.target_position_axis_error[on_rule] * mm / 1000.0
    angle_axis = evaluation.target_orientation_axis_error_rad[on_rule]
    return {
        "meets_ikbench_tol": bool(
            np.all(position * mm <= POSITION_TOL_MM) and np.all(angle <= ORIENTATION_TOL_DEG)
        ),
        "meets_tracik_tol": bool(
            np.all(position_axis <= TRACIK_AXIS_TOL) and np.all(angle_axis <= TRACIK_AXIS_TOL)
        ),
    }


def attempt_columns(
    job: Job, restarts: int, time_to_success_s: float, run_times_s: list[float]
) -> dict[str, Any]:
    """The restart and timing columns: restarts used, solve time until the verified start
    ended (NaN: no success), the budget and restart allowance, the timing runs and their
    spread (max - min, s)."""
    budget = job.attempts.budget_s
    return {
        "restarts": restarts,
        "time_to_success_s": time_to_success_s,
        "budget_ms": math.nan if budget is None else budget * 1e3,
        "max_restarts": job.attempts.restarts,
        "timing_runs": len(run_times_s),
        "wall_time_spread_s": max(run_times_s) - min(run_times_s),
    }


def build_row(
    job: Job, result: Result, evaluation: Evaluation, wall_time_s: float, status: str
) -> dict[str, Any]:
    """The row of one solve. Lengths are converted to mm, angles to degrees."""
    problem, variant = job.problem, job.variant
    mm = problem.robot.mm_per_unit
    target_level = np.array([t.level for t in problem.targets])
    iterations = int(result.iterations)
    rule = problem.stopping
    row: dict[str, Any] = {
        "problem_id": problem.id,
        "problem_hash": problem.content_hash(),
        "suite": job.suite or problem.family,
        "family": problem.family,
        "robot": problem.robot.name,
        "dof": problem.robot.nv,
        "length_unit": problem.robot.length_unit,
        "n_levels": problem.n_levels,
        "n_targets": len(problem.targets),
        "tags": tuple(str(tag) for tag in problem.tags),
        "seed": problem.seed if problem.seed is not None else "",
        "stop_energy_tol": _nan_if_none(rule.energy_tol),
        "stop_position_tol_mm": _nan_if_none(rule.position_tol, mm),
        "stop_orientation_tol_deg": _nan_if_none(rule.orientation_tol_deg),
        "stop_levels": tuple(int(level) for level in rule.levels),
        "max_iter": problem.max_iter,
        "method": variant.name,
        "method_label": variant.label,
        **{PARAM_PREFIX + key: value for key, value in sorted(variant.params.items())},
        "non_default_params": tuple(str(name) for name in variant.non_default),
        "solver_split": declared_split(job),
        "status": status,
        "method_status": str(result.status),
        "verified": bool(evaluation.converged),
        **tolerance_checks(problem, evaluation),
        "message": result.message,
        "iterations": iterations,
        "wall_time_s": wall_time_s,
        "time_per_iter_s": wall_time_s / iterations if iterations > 0 else math.nan,
        "prepare_time_s": math.nan,  # set by the solve (bench/run/solve.py)
        **attempt_columns(job, 0, wall_time_s if evaluation.converged else math.nan, [wall_time_s]),
        "limit_violation": evaluation.limit_violation,
        "q_dist_rad": evaluation.q_distance,
        "negative_gap": False,  # set by the reference pass (bench/run/reference_pass.py)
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
        row[f"energy_ref_l{level}"] = _nan_if_none(reference)
        row[f"energy_gap_l{level}"] = (
            math.nan if reference is None else float(evaluation.level_energy[level]) - reference
        )
        row[f"energy_ref_source_l{level}"] = "" if reference is None else KNOWN_SOURCE
    for i, target in enumerate(problem.targets):
        row[f"t{i}_frame"] = target.frame
        row[f"t{i}_target_mm"] = vector("t{i}_target_mm", np.asarray(target.position) * mm)
        row[f"t{i}_level"] = target.level
        row[f"t{i}_pos_err_mm"] = float(evaluation.target_position_error[i]) * mm
        row[f"t{i}_rot_err_deg"] = (
            float(evaluation.target_orientation_error_deg[i])
            if target.has_orientation
            else math.nan
        )
    row["q0_rad"] = vector("q0_rad", job.problem_for_start.q0)
    row["q_final_rad"] = vector("q_final_rad", result.q)
    if job.record_traces:
        row |= _traces(job, result)
    return row | environment_columns(job)


def declared_split(job: Job) -> str:
    """The split the job's method class declares (:func:`solver_split`: ``prepared`` or
    ``per-solve``); empty for a method this process does not know. A solve replaces it by
    its solver's own."""
    try:
        return solver_split(get_method_class(job.variant.name))
    except UnknownMethodError:
        return ""


def environment_columns(job: Job) -> dict[str, Any]:
    """The row's environment, ``{name: version}`` of the harness's distributions and those
    the job's method declares (only the harness's for a method this process does not know),
    and its ``env_id``."""
    try:
        names = job.variant.distributions
    except UnknownMethodError:
        names = ()
    env_id, versions = _environment_of(tuple(names))
    return {ENV_COLUMN: env_id, ENVIRONMENT: dict(versions)}


@lru_cache(maxsize=256)
def _environment_of(names: tuple[str, ...]) -> tuple[str, dict[str, str]]:
    """(env_id, versions) of the harness's distributions and ``names`` (installed versions
    do not change while a process runs; each row gets a copy of the versions)."""
    versions = dict(environment(names))
    return environment_id(versions), versions
