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
from methods.registry import MethodVariant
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


def checked_result(problem: Problem, variant: MethodVariant, result: Any) -> Result:
    """Turn whatever ``solve`` returned into a Result; malformed output becomes ``error``."""
    who = f"method {variant.label!r}"
    if not isinstance(result, Result):
        return _error_result(problem, f"{who} returned {type(result).__name__}, not a Result")
    q = np.asarray(result.q, dtype=float) if result.q is not None else np.zeros(0)
    if q.shape != (problem.robot.nq,):
        return _error_result(
            problem, f"{who} returned q of shape {q.shape}, expected ({problem.robot.nq},)"
        )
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


def solve_one(problem: Problem, variant: MethodVariant, suite: str = "") -> Solve:
    """Solve ``problem`` with ``variant``; exceptions are recorded, never raised."""
    try:
        method = variant.create()
    except Exception as exc:  # a method that cannot even be built is an error row
        result, wall = _error_result(problem, f"{type(exc).__name__}: {exc}"), 0.0
    else:
        start = time.perf_counter()
        try:
            raw = method.solve(problem)
        except Exception as exc:
            wall = time.perf_counter() - start
            where = traceback.extract_tb(exc.__traceback__)[-1]
            result = _error_result(
                problem,
                f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:{where.lineno})",
            )
        else:
            wall = time.perf_counter() - start
            result = checked_result(problem, variant, raw)
    result.wall_time_s = wall
    evaluation = evaluate(problem, result.q)
    status = verdict(result, evaluation.converged, evaluation.finite)
    row = build_row(problem, variant, result, evaluation, wall, str(status), suite)
    return Solve(problem, variant, result, row)


def run_jobs(
    jobs: Sequence[tuple[str, Problem, MethodVariant]],
    *,
    quiet: bool = False,
    description: str = "solves",
) -> list[Solve]:
    """Solve each (suite, problem, variant) serially, with a progress bar on a terminal."""
    solves: list[Solve] = []
    failures = 0
    bar = tqdm(
        total=len(jobs),
        desc=description,
        unit="solve",
        disable=quiet or not sys.stderr.isatty(),
        file=sys.stderr,
    )
    with bar:
        for suite, problem, variant in jobs:
            solve = solve_one(problem, variant, suite)
            failures += solve.row["status"] != Status.CONVERGED
            solves.append(solve)
            bar.set_postfix(not_converged=failures, refresh=False)
            bar.update()
    return solves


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
