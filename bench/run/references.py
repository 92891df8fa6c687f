"""The best known optimum of every level, after the solves, on the run's workers.

A problem whose optimum is known (reachable and pose targets: zero; the paper's analytic
V1*) costs nothing. For every other problem, one task on the run's executor solves the
SciPy reference (:func:`ikbench.problems.reference_solver.solve_reference`, cached) and
polishes every verified final configuration of the run with it
(:func:`ikbench.problems.best_known.best_known`); the rows then get ``energy_ref_l{L}``,
``energy_gap_l{L}`` and ``energy_ref_source_l{L}`` (which gave the best known value).

A verified row's gap below minus twice the level's slack (the slack under which the reference
solver holds higher levels, :func:`ikbench.problems.reference_solver.level_slack`) is a defect
of the reference (a method reached lower than the best known solution while meeting the higher
levels to its own tolerance), counted in :class:`ReferencePass` and flagged in the report,
never read as a method beating the optimum.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ikbench.bench.results import parse_vector
from ikbench.bench.run.batch import progress_bar
from ikbench.bench.run.executors import Executor
from ikbench.bench.run.solve import Solve
from ikbench.problems import Problem
from ikbench.problems.best_known import BestKnown, best_known
from ikbench.problems.reference_solver import level_slack, needs_reference


@dataclass(frozen=True)
class ReferenceTask:
    """One problem (``key``: id and content hash) and the labelled finals (q, rad) of its
    verified solves."""

    key: tuple[str, str]
    problem: Problem
    finals: tuple[tuple[str, np.ndarray], ...]


@dataclass(frozen=True)
class ReferencePass:
    """What the reference pass did: problems solved, finals polished, wall time (s),
    verified rows whose gap is negative beyond the slack (defects of the reference), and
    the problems whose result the cache held (the same finals polished by an earlier run)."""

    problems: int
    polished: int
    wall_time_s: float
    negative_gaps: int
    failed: tuple[str, ...] = ()  # "problem id: message" of the references that raised
    cached: int = 0  # problems whose best known optima were read from the cache

    def metadata(self, run_wall_s: float) -> dict[str, Any]:
        """run.json entries, with the pass's share of the run's wall time."""
        total = run_wall_s + self.wall_time_s
        return {
            "reference_problems": self.problems,
            "reference_polished_finals": self.polished,
            "reference_cached_problems": self.cached,
            "reference_wall_s": round(self.wall_time_s, 3),
            "reference_negative_gaps": self.negative_gaps,
            "reference_share_of_wall": round(self.wall_time_s / total, 4) if total > 0 else 0.0,
            "reference_failures": list(self.failed),
        }


def problem_key(solve: Solve) -> tuple[str, str]:
    """The problem of a solve: its id and content hash."""
    return solve.job.problem.id, str(solve.row["problem_hash"])


def reference_tasks(solves: Sequence[Solve]) -> list[ReferenceTask]:
    """One task per distinct problem that needs a reference, in first-seen order."""
    finals: dict[tuple[str, str], list[tuple[str, np.ndarray]]] = {}
    problems: dict[tuple[str, str], Problem] = {}
    for solve in solves:
        problem = solve.job.problem
        if not needs_reference(problem):
            continue
        key = problem_key(solve)
        problems.setdefault(key, problem)
        entries = finals.setdefault(key, [])
        if solve.row["verified"]:
            entries.append((solve.row["method_label"], parse_vector(solve.row["q_final_rad"])))
    return [ReferenceTask(key, problems[key], tuple(finals[key])) for key in problems]


FAILED_PREFIX = "failed: "  # energy_ref_source_l{L} of a problem whose reference raised


def solve_task(task: ReferenceTask) -> BestKnown:
    """The best known optima of one task's problem (run on a worker). If the reference
    solver raises, every level's optimum is unknown and its source says why: the solves
    are kept, and the run reports the failure."""
    try:
        return best_known(task.problem, task.finals)
    except Exception as exc:
        n = task.problem.n_levels
        return BestKnown((None,) * n, (f"{FAILED_PREFIX}{type(exc).__name__}: {exc}",) * n, 0)


def apply_best_known(row: dict[str, Any], problem: Problem, best: BestKnown) -> bool:
    """Set the row's reference, gap and source columns of every level from ``best``;
    whether the row is verified with a gap below minus twice the level's slack."""
    negative = False
    for level, (value, source) in enumerate(zip(best.level_energy, best.source, strict=True)):
        row[f"energy_ref_source_l{level}"] = source
        if value is None:
            row[f"energy_ref_l{level}"] = row[f"energy_gap_l{level}"] = math.nan
            continue
        gap = float(row[f"energy_l{level}"]) - float(value)
        row[f"energy_ref_l{level}"], row[f"energy_gap_l{level}"] = float(value), gap
        negative |= gap < -2 * level_slack(problem, level, float(value))
    row["negative_gap"] = negative = negative and bool(row["verified"])
    return negative


def complete_references(
    solves: Sequence[Solve], executor: Executor, *, quiet: bool = False
) -> ReferencePass:
    """Fill every row's reference columns, the unknown optima solved on ``executor``."""
    start = time.perf_counter()
    tasks = reference_tasks(solves)
    by_problem: dict[tuple[str, str], list[Solve]] = {}
    for solve in solves:
        by_problem.setdefault(problem_key(solve), []).append(solve)
    polished = negative = cached = 0
    failed: list[str] = []
    results: Iterator[BestKnown] = executor.map(solve_task, tasks)
    with progress_bar(len(tasks), quiet=quiet, description="references") as bar:
        for task, best in zip(tasks, results, strict=True):
            for solve in by_problem[task.key]:
                negative += apply_best_known(solve.row, task.problem, best)
            polished += 0 if best.cached else best.polished
            cached += best.cached
            if best.source and best.source[0].startswith(FAILED_PREFIX):
                failed.append(f"{task.problem.id}: {best.source[0][len(FAILED_PREFIX) :]}")
            bar.update()
    elapsed = time.perf_counter() - start
    return ReferencePass(len(tasks), polished, elapsed, negative, tuple(failed), cached)
