"""The harness: every method on every problem, timed around the solve alone, judged by
the common evaluator."""

from __future__ import annotations

import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from bench.rows import build_row
from methods.registry import MethodVariant, method_origin
from problems import Problem, Result, Status, evaluate


@dataclass
class Solve:
    """One finished solve: the method's result, the evaluator's verdict and the CSV row."""

    problem: Problem
    variant: MethodVariant
    result: Result
    row: dict[str, Any]


def _error_result(problem: Problem, message: str) -> Result:
    return Result(
        q=np.array(problem.q0, dtype=float), status=Status.ERROR, iterations=0, message=message
    )


def describe_variant(variant: MethodVariant) -> str:
    """``method 'label'``, plus ``(plugin ORIGIN)`` when a plugin registered the method."""
    origin = method_origin(variant.name)
    return f"method {variant.label!r}" + (f" (plugin {origin})" if origin else "")


def checked_result(problem: Problem, variant: MethodVariant, result: Any) -> Result:
    """Turn whatever ``solve`` returned into a Result; malformed output becomes ``error``.

    A q of the wrong size or type, or a non-integer iteration count, is an ``error``; a
    non-finite q keeps the method's status (the verdict is ``diverged``) and the message
    says so. Messages name the method and, for a plugin method, the plugin.
    """
    who = describe_variant(variant)
    if not isinstance(result, Result):
        return _error_result(problem, f"{who} returned {type(result).__name__}, not a Result")
    try:
        q = np.asarray(result.q, dtype=float) if result.q is not None else np.zeros(0)
    except (TypeError, ValueError) as exc:
        return _error_result(problem, f"{who} returned a q that is not numeric: {exc}")
    if q.shape != (problem.robot.nq,):
        return _error_result(
            problem, f"{who} returned q of shape {q.shape}, expected ({problem.robot.nq},)"
        )
    if not isinstance(result.iterations, int | np.integer) or result.iterations < 0:
        return _error_result(
            problem, f"{who} returned iterations={result.iterations!r}, not an int >= 0"
        )
    if not np.isfinite(q).all():
        bad = int(np.count_nonzero(~np.isfinite(q)))
        note = f"{who} returned a non-finite q ({bad} of {q.size} entries)"
        result.message = f"{result.message}; {note}" if result.message else note
    result.q = q
    return result


def verdict(result: Result, converged: bool, finite: bool) -> Status:
    """The harness status: ``converged`` only when the common evaluator says so."""
    if result.status == Status.ERROR:
        return Status.ERROR
    if result.status == Status.TIMEOUT:
        return Status.TIMEOUT
    if not finite:
        return Status.DIVERGED
    if converged:
        return Status.CONVERGED
    if result.status == Status.CONVERGED:
        return Status.UNVERIFIED
    return Status(result.status)


def judge_solve(
    problem: Problem, variant: MethodVariant, outcome: Any, wall_time_s: float, suite: str = ""
) -> Solve:
    """The Solve of one finished ``solve`` call, judged by the common evaluator.

    Args:
        problem: The problem solved.
        variant: The method variant that solved it.
        outcome: What ``solve`` returned, or the exception it raised.
        wall_time_s: Wall time of the ``solve`` call alone, in seconds.
        suite: Suite name for the row.
    """
    if isinstance(outcome, BaseException):
        where = traceback.extract_tb(outcome.__traceback__)
        at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
        message = f"{type(outcome).__name__}: {outcome}{at}"
        if method_origin(variant.name):
            message = f"{describe_variant(variant)} raised {message}"
        result = _error_result(problem, message)
    else:
        result = checked_result(problem, variant, outcome)
    result.wall_time_s = wall_time_s
    evaluation = evaluate(problem, result.q)
    result.evaluation = evaluation
    status = verdict(result, evaluation.converged, evaluation.finite)
    row = build_row(problem, variant, result, evaluation, wall_time_s, str(status), suite)
    return Solve(problem, variant, result, row)


def solve_one(problem: Problem, variant: MethodVariant, suite: str = "") -> Solve:
    """Solve ``problem`` with ``variant``; exceptions are recorded, never raised."""
    try:
        method = variant.create()
    except Exception as exc:  # a method that cannot even be built is an error row
        return judge_solve(problem, variant, exc, 0.0, suite)
    start = time.perf_counter()
    try:
        outcome = method.solve(problem)
    except Exception as exc:
        outcome = exc
    wall = time.perf_counter() - start
    return judge_solve(problem, variant, outcome, wall, suite)


FAILED_STATUSES = frozenset({Status.ERROR, Status.TIMEOUT})


def progress_bar(total: int, *, quiet: bool, description: str, initial: int = 0) -> tqdm:
    """A tqdm bar on stderr (solves done, ETA), shown after 1 s, only on a terminal."""
    return tqdm(
        total=total,
        initial=initial,
        desc=description,
        unit="solve",
        delay=1.0,
        disable=quiet or not sys.stderr.isatty(),
        file=sys.stderr,
    )


def run_jobs(
    jobs: Sequence[tuple[str, Problem, MethodVariant]],
    *,
    quiet: bool = False,
    description: str = "solves",
    executor: Any = None,
    store: Any = None,
) -> list[Solve]:
    """Solve each (suite, problem, variant), with a progress bar on a terminal.

    Args:
        jobs: (suite, problem, variant) triples.
        quiet: No progress bar.
        description: Progress bar label.
        executor: A :mod:`bench.executors` executor; default serial, in this process.
        store: A :class:`bench.store.ResultStore` that gets each row as it finishes.

    Returns:
        The solves in job order, whatever order they finished in.
    """
    if executor is None:
        from bench.executors import SerialExecutor

        executor = SerialExecutor()
    solves: dict[int, Solve] = {}
    not_converged = failed = 0
    with progress_bar(len(jobs), quiet=quiet, description=description) as bar:
        for index, solve in executor.solves(jobs):
            if store is not None:
                store.append(solve.row)
            solves[index] = solve
            not_converged += solve.row["status"] != Status.CONVERGED
            failed += solve.row["status"] in FAILED_STATUSES
            bar.set_postfix(not_converged=not_converged, failed=failed, refresh=False)
            bar.update()
    return [solves[i] for i in sorted(solves)]


def run(
    problems: Sequence[tuple[str, Problem]] | Sequence[Problem],
    variants: Sequence[MethodVariant],
    *,
    quiet: bool = False,
    description: str = "solves",
) -> list[Solve]:
    """Cross product problems x variants (problems may be (suite, problem) pairs)."""
    pairs = [(p if isinstance(p, tuple) else ("", p)) for p in problems]
    jobs = [(suite, problem, variant) for suite, problem in pairs for variant in variants]
    return run_jobs(jobs, quiet=quiet, description=description)


def results_frame(solves: Iterable[Solve]) -> pd.DataFrame:
    """Rows as a DataFrame, columns in first-seen order."""
    return pd.DataFrame([s.row for s in solves])


def write_results(frame: pd.DataFrame, out_dir: Path) -> Path:
    """Write ``results.csv`` into ``out_dir`` (created if needed); returns its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "results.csv"
    frame.to_csv(path, index=False)
    return path
