"""Solving one job: the method timed around ``solve`` alone, then judged by the common
evaluator; whatever happens (an exception, a malformed result, a timeout, a dead worker)
becomes a row."""

from __future__ import annotations

import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ikbench.bench.results import parse_vector
from ikbench.bench.run.job import Job
from ikbench.bench.run.rows import build_row
from ikbench.methods import method_origin
from ikbench.problems import Result, Status, evaluate


@dataclass
class Solve:
    """One finished solve: the job, the method's result and the row (with the verdict)."""

    job: Job
    result: Result
    row: dict[str, Any]

    @classmethod
    def from_row(cls, job: Job, row: Mapping[str, Any]) -> Solve:
        """The Solve of ``job`` whose row was made elsewhere (a worker, a resumed store);
        its result is rebuilt from the row (no trace, no info)."""
        result = Result(
            q=parse_vector(row.get("q_final_rad")),
            status=Status(row["method_status"]),
            iterations=int(row["iterations"]),
            message=str(row.get("message") or ""),
            wall_time_s=float(row["wall_time_s"]),
        )
        return cls(job, result, dict(row))


def describe_method(job: Job) -> str:
    """``method 'label'``, plus ``(plugin ORIGIN)`` when a plugin registered the method."""
    origin = method_origin(job.variant.name)
    return f"method {job.variant.label!r}" + (f" (plugin {origin})" if origin else "")


def verdict(result: Result, converged: bool, finite: bool) -> Status:
    """The harness status: ``converged`` only when the common evaluator says so."""
    if result.status in (Status.ERROR, Status.TIMEOUT):
        return Status(result.status)
    if not finite:
        return Status.DIVERGED
    if converged:
        return Status.CONVERGED
    if result.status == Status.CONVERGED:
        return Status.UNVERIFIED
    return Status(result.status)


def judge(job: Job, result: Result, wall_time_s: float) -> Solve:
    """The Solve of a checked result: the common evaluator's verdict and the row."""
    result.wall_time_s = wall_time_s
    evaluation = evaluate(job.problem, result.q)
    result.evaluation = evaluation
    status = verdict(result, evaluation.converged, evaluation.finite)
    return Solve(job, result, build_row(job, result, evaluation, wall_time_s, str(status)))


def unfinished(job: Job, status: Status, message: str, wall_time_s: float) -> Solve:
    """The Solve of a job that produced no result (an exception, a malformed result, a
    timeout, a dead worker): status and message as given, judged at q0."""
    q0 = np.array(job.problem.q0, dtype=float)
    return judge(job, Result(q=q0, status=status, iterations=0, message=message), wall_time_s)


def checked_result(job: Job, result: Any, wall_time_s: float) -> Solve:
    """Judge whatever ``solve`` returned; malformed output becomes an ``error`` row.

    A q of the wrong size or type, or a non-integer iteration count, is an ``error``; a
    non-finite q keeps the method's status (the verdict is ``diverged``) and the message
    says so. Messages name the method and, for a plugin method, the plugin.
    """
    who, nq = describe_method(job), job.problem.robot.nq
    if not isinstance(result, Result):
        message = f"{who} returned {type(result).__name__}, not a Result"
        return unfinished(job, Status.ERROR, message, wall_time_s)
    try:
        q = np.asarray(result.q, dtype=float) if result.q is not None else np.zeros(0)
    except (TypeError, ValueError) as exc:
        message = f"{who} returned a q that is not numeric: {exc}"
        return unfinished(job, Status.ERROR, message, wall_time_s)
    if q.shape != (nq,):
        message = f"{who} returned q of shape {q.shape}, expected ({nq},)"
        return unfinished(job, Status.ERROR, message, wall_time_s)
    if np.isfinite(q).all() and not job.problem.robot.is_configuration(q):
        message = f"{who} returned a q that is not a configuration (a (cos, sin) pair or a "
        message += "quaternion without unit norm)"
        return unfinished(job, Status.ERROR, message, wall_time_s)
    if not isinstance(result.iterations, int | np.integer) or result.iterations < 0:
        message = f"{who} returned iterations={result.iterations!r}, not an int >= 0"
        return unfinished(job, Status.ERROR, message, wall_time_s)
    if not np.isfinite(q).all():
        bad = int(np.count_nonzero(~np.isfinite(q)))
        note = f"{who} returned a non-finite q ({bad} of {q.size} entries)"
        result.message = f"{result.message}; {note}" if result.message else note
    result.q = q
    return judge(job, result, wall_time_s)


def judge_outcome(job: Job, outcome: Any, wall_time_s: float) -> Solve:
    """The Solve of one ``solve`` call: what it returned, or the exception it raised."""
    if not isinstance(outcome, BaseException):
        return checked_result(job, outcome, wall_time_s)
    where = traceback.extract_tb(outcome.__traceback__)
    at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
    message = f"{type(outcome).__name__}: {outcome}{at}"
    if method_origin(job.variant.name):
        message = f"{describe_method(job)} raised {message}"
    return unfinished(job, Status.ERROR, message, wall_time_s)


def solve_one(job: Job) -> Solve:
    """Solve ``job`` with a fresh method instance; exceptions are recorded, never raised."""
    try:
        method = job.variant.create()
    except Exception as exc:  # a method that cannot even be built is an error row
        return judge_outcome(job, exc, 0.0)
    start = time.perf_counter()
    try:
        outcome = method.solve(job.problem)
    except Exception as exc:
        outcome = exc
    wall = time.perf_counter() - start
    return judge_outcome(job, outcome, wall)
