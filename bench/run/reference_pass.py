"""The run's reference pass: the best known optimum of every level, after the solves, on
the run's workers.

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

Each problem's result is also a *reference record* (:func:`best_known_record`: the optima,
their sources and the digest of the finals polished), which the pipeline keeps in the
store beside the rows. A resume reuses the record of a problem whose verified finals are
the same (same labels and bits), so that resuming a finished run polishes nothing; a
record of a failed reference is not reused (the resume tries again).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ikbench.bench.run.batch import progress_bar
from ikbench.bench.run.executors import Executor
from ikbench.bench.run.solve import Solve
from ikbench.bench.run.store import ProblemKey
from ikbench.problems import Problem
from ikbench.problems.best_known import BestKnown, best_known
from ikbench.problems.reference_solver import level_slack, needs_reference


@dataclass(frozen=True)
class ReferenceTask:
    """One problem (``key``: id and content hash) and the labelled finals (q, rad) of its
    verified solves."""

    key: ProblemKey
    problem: Problem
    finals: tuple[tuple[str, np.ndarray], ...]

    @property
    def digest(self) -> str:
        """16 hex digits of the SHA-256 of the finals' labels and bits, in order."""
        digest = hashlib.sha256()
        for label, q in self.finals:
            digest.update(label.encode())
            digest.update(np.asarray(q, dtype=float).tobytes())
        return digest.hexdigest()[:16]


@dataclass(frozen=True)
class ReferencePass:
    """What the reference pass did: problems solved, finals polished, wall time (s),
    verified rows whose gap is negative beyond the slack (defects of the reference), the
    problems whose result the cache held (the same finals polished by an earlier run) or
    the store (this run's own record, on a resume), and every problem's record."""

    problems: int
    polished: int
    wall_time_s: float
    negative_gaps: int
    failed: tuple[str, ...] = ()  # "problem id: message" of the references that raised
    cached: int = 0  # problems whose best known optima were read from the cache
    stored: int = 0  # problems whose record in the run's store was reused
    records: tuple[dict[str, Any], ...] = ()  # one per problem (best_known_record)

    def metadata(self, run_wall_s: float) -> dict[str, Any]:
        """run.json entries, with the pass's share of the run's wall time."""
        total = run_wall_s + self.wall_time_s
        return {
            "reference_problems": self.problems,
            "reference_polished_finals": self.polished,
            "reference_cached_problems": self.cached,
            "reference_stored_problems": self.stored,
            "reference_wall_s": round(self.wall_time_s, 3),
            "reference_negative_gaps": self.negative_gaps,
            "reference_share_of_wall": round(self.wall_time_s / total, 4) if total > 0 else 0.0,
            "reference_failures": list(self.failed),
        }


def problem_key(solve: Solve) -> ProblemKey:
    """The problem of a solve: its id and content hash."""
    return solve.job.problem.id, str(solve.row["problem_hash"])


def reference_tasks(solves: Sequence[Solve]) -> list[ReferenceTask]:
    """One task per distinct problem that needs a reference, in first-seen order."""
    finals: dict[ProblemKey, list[tuple[str, np.ndarray]]] = {}
    problems: dict[ProblemKey, Problem] = {}
    for solve in solves:
        problem = solve.job.problem
        if not needs_reference(problem):
            continue
        key = problem_key(solve)
        problems.setdefault(key, problem)
        entries = finals.setdefault(key, [])
        if solve.row["verified"]:
            q = np.asarray(solve.row["q_final_rad"], dtype=float)
            entries.append((solve.row["method_label"], q))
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


def best_known_record(task: ReferenceTask, best: BestKnown) -> dict[str, Any]:
    """The store's record of one problem's best known optima (JSON values)."""
    return {
        "problem_id": task.key[0],
        "problem_hash": task.key[1],
        "finals": task.digest,
        "level_energy": list(best.level_energy),
        "source": list(best.source),
        "polished": best.polished,
    }


def stored_best_known(task: ReferenceTask, record: Mapping[str, Any] | None) -> BestKnown | None:
    """The best known optima of ``task``'s problem from its stored record, if the record is
    of the same finals and not of a failed reference; else None."""
    if record is None or record.get("finals") != task.digest:
        return None
    source = tuple(str(s) for s in record["source"])
    if len(source) != task.problem.n_levels or any(s.startswith(FAILED_PREFIX) for s in source):
        return None
    energy = tuple(None if v is None else float(v) for v in record["level_energy"])
    return BestKnown(energy, source, int(record["polished"]), cached=True)


def run_reference_pass(
    solves: Sequence[Solve],
    executor: Executor,
    *,
    stored: Mapping[ProblemKey, Mapping[str, Any]] | None = None,
    quiet: bool = False,
) -> ReferencePass:
    """Fill every row's reference columns: from the ``stored`` record of a problem with the
    same finals, else solved on ``executor``."""
    start = time.perf_counter()
    tasks = reference_tasks(solves)
    by_problem: dict[ProblemKey, list[Solve]] = {}
    for solve in solves:
        by_problem.setdefault(problem_key(solve), []).append(solve)
    known = {task.key: stored_best_known(task, (stored or {}).get(task.key)) for task in tasks}
    todo = [task for task in tasks if known[task.key] is None]
    polished = negative = cached = 0
    failed: list[str] = []
    records: list[dict[str, Any]] = []
    results: Iterator[BestKnown] = executor.map(solve_task, todo)
    with progress_bar(len(todo), quiet=quiet, description="references") as bar:
        for task in tasks:
            best = known[task.key]
            if best is None:
                best = next(results)
                polished += 0 if best.cached else best.polished
                cached += best.cached
                bar.update()
            for solve in by_problem[task.key]:
                negative += apply_best_known(solve.row, task.problem, best)
            if best.source and best.source[0].startswith(FAILED_PREFIX):
                failed.append(f"{task.problem.id}: {best.source[0][len(FAILED_PREFIX) :]}")
            records.append(best_known_record(task, best))
    elapsed = time.perf_counter() - start
    reused = len(tasks) - len(todo)
    return ReferencePass(
        len(tasks), polished, elapsed, negative, tuple(failed), cached, reused, tuple(records)
    )
