"""The solves of a run: the jobs not yet in the store, on the caller's executor, each row
appended to the store as it finishes, with a progress bar.

Rows go to ``results.jsonl`` in the output directory as solves finish. A resumed store
keeps the rows already there, and only the jobs whose :attr:`ikbench.bench.run.job.Job.key`
it lacks run. On Ctrl-C (SIGINT), SIGTERM or SIGHUP, the workers are stopped,
``results.csv`` is written from the store with every finished row, and
:class:`RunInterrupted` says where they are (``ikbench run`` then exits with status 130).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from ikbench.bench.processes import interrupt_on_stop_signals
from ikbench.bench.results import write_results
from ikbench.bench.run.executors import Executor, SerialExecutor, executor_metadata
from ikbench.bench.run.job import Job, SolveKey, row_key
from ikbench.bench.run.solve import Solve
from ikbench.bench.run.store import ResultStore, ordered_rows
from ikbench.methods import MethodVariant
from ikbench.problems import Problem, Status

FAILED_STATUSES = frozenset({Status.ERROR, Status.TIMEOUT})


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP stopped the run; every finished solve is kept in its store.
    The message says where, and how to finish the run."""


PLAIN_PROGRESS_EVERY_S = 10.0
POSTFIX_EVERY_S = 0.1  # the progress bar's failure counts are updated at most this often


class LineProgress:
    """Progress for a log (no terminal, e.g. under ``make`` in CI): a line on stderr about
    every ``every_s`` seconds, ``description: done / total (percent), elapsed, ETA``, and a
    last one at the end; the same calls as a tqdm bar."""

    def __init__(
        self,
        total: int,
        description: str,
        initial: int = 0,
        every_s: float = PLAIN_PROGRESS_EVERY_S,
    ) -> None:
        self.total, self.description, self.n = total, description, initial
        self.every_s, self.postfix = every_s, ""
        self.start = self.last = time.monotonic()
        self.initial = initial

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self.last >= self.every_s:
            self.last = now
            self._print(now)

    def close(self) -> None:
        if self.n > self.initial:
            self._print(time.monotonic(), final=True)

    def _print(self, now: float, final: bool = False) -> None:
        elapsed = now - self.start
        done = self.n - self.initial
        left = self.total - self.n
        eta = f", ETA {left * elapsed / done:.0f} s" if done and left and not final else ""
        percent = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        extra = f", {self.postfix}" if self.postfix else ""
        print(
            f"{self.description}: {self.n}/{self.total}{percent}, {elapsed:.0f} s{eta}{extra}",
            file=sys.stderr,
            flush=True,
        )


def progress_bar(
    total: int, *, quiet: bool, description: str, initial: int = 0
) -> tqdm | LineProgress:
    """Progress on stderr: a tqdm bar (done, ETA, shown after 1 s) on a terminal, else a
    line every 10 s (:class:`LineProgress`); nothing when ``quiet``."""
    if not quiet and not sys.stderr.isatty():
        return LineProgress(total, description, initial)
    return tqdm(
        total=total,
        initial=initial,
        desc=description,
        unit="solve",
        delay=1.0,
        disable=quiet,
        file=sys.stderr,
    )


def _counted(counts: tuple[int, int, int], status: Status) -> tuple[int, int, int]:
    """The progress counts with one more solve of ``status``: a problem outside the method's
    capabilities is no solve that did not converge."""
    unconverged, outside, failed = counts
    if status == Status.NOT_APPLICABLE:
        return unconverged, outside + 1, failed
    if status != Status.CONVERGED:
        return unconverged + 1, outside, failed + (status in FAILED_STATUSES)
    return counts


def _show_counts(bar: tqdm | LineProgress, counts: tuple[int, int, int]) -> None:
    unconverged, outside, failed = counts
    bar.set_postfix(not_converged=unconverged, not_applicable=outside, failed=failed, refresh=False)


def run_jobs(
    jobs: Sequence[Job],
    *,
    quiet: bool = False,
    description: str = "solves",
    executor: Executor | None = None,
    store: ResultStore | None = None,
) -> list[Solve]:
    """Solve each job, with a progress bar on a terminal.

    Args:
        jobs: The jobs.
        quiet: No progress bar.
        description: Progress bar label.
        executor: Where the solves run; default serial, in this process.
        store: Gets each row as it finishes.

    Returns:
        The solves in job order, whatever order they finished in.
    """
    executor = executor or SerialExecutor()
    solves: dict[int, Solve] = {}
    counts = (0, 0, 0)  # (not converged, not applicable, failed) so far
    shown: tuple[int, int, int] | None = None  # as the bar says them
    shown_at = -math.inf
    with progress_bar(len(jobs), quiet=quiet, description=description) as bar:
        for batch in executor.batches(jobs):
            if store is not None:  # the rows that finished together, in one write
                store.extend([s.row for _, s in batch], [s.encoded for _, s in batch])
            for index, solve in batch:
                solves[index] = solve
                counts = _counted(counts, solve.row["status"])
            # tqdm's set_postfix costs about 12 us: the counts are updated at most every
            # POSTFIX_EVERY_S (a display refreshes about as often), and at the end
            if counts != shown and time.monotonic() - shown_at >= POSTFIX_EVERY_S:
                shown, shown_at = counts, time.monotonic()
                _show_counts(bar, counts)
            bar.update(len(batch))
        if counts != shown:
            _show_counts(bar, counts)
    return [solves[i] for i in sorted(solves)]


def write_partial_csv(store: ResultStore, jobs: Sequence[Job]) -> Path:
    """``results.csv`` from every row in the store, in job order."""
    return write_results(ordered_rows(store.rows, [job.key for job in jobs]), store.path.parent)


def run_batch(
    jobs: Sequence[Job],
    store: ResultStore,
    executor: Executor,
    *,
    quiet: bool = False,
    time_limit_s: float | None = None,
) -> tuple[list[Solve], dict[str, Any]]:
    """Run the jobs ``store`` lacks on ``executor`` (which the caller makes and closes);
    every solve of ``jobs`` in job order, and the execution's run.json entries
    (``time_limit_s``, the executor's limit, is recorded there).

    Raises:
        RunInterrupted: after Ctrl-C / SIGTERM / SIGHUP, once the finished rows are saved
            in the store and in ``results.csv``.
    """
    keys = [job.key for job in jobs]
    stored = {row_key(row): row for row in store.rows}
    todo = [job for job, key in zip(jobs, keys, strict=True) if key not in stored]
    start = time.perf_counter()
    try:
        with interrupt_on_stop_signals():
            new = run_jobs(todo, quiet=quiet, executor=executor, store=store)
    except KeyboardInterrupt:
        store.sync()
        path = write_partial_csv(store, jobs)
        raise RunInterrupted(
            f"interrupted; {len(store.rows)} of {len(jobs)} solves saved in {store.path} and "
            f"{path}; finish with: ikbench run ... --resume {store.path.parent}"
        ) from None
    solves = _merge(jobs, keys, stored, new)
    meta = executor_metadata(executor, time_limit_s)
    meta.update(
        resumed_solves=len(jobs) - len(todo),
        new_solves=len(todo),
        execution_wall_s=round(time.perf_counter() - start, 3),
    )
    stray = len(set(stored) - set(keys))
    if stray:
        meta["stored_rows_not_in_run"] = stray
    return solves, meta


def _merge(
    jobs: Sequence[Job],
    keys: Sequence[SolveKey],
    stored: dict[SolveKey, dict[str, Any]],
    new: Sequence[Solve],
) -> list[Solve]:
    """Stored and new solves, in job order."""
    fresh = iter(new)
    return [
        Solve.from_row(job, stored[key]) if key in stored else next(fresh)
        for job, key in zip(jobs, keys, strict=True)
    ]


def run(
    problems: Sequence[Problem], variants: Sequence[MethodVariant], *, quiet: bool = False
) -> list[Solve]:
    """Every problem solved by every variant, in this process; the solves in problem-major
    order (they run grouped by variant and structure)."""
    return run_jobs([Job(p, v) for p in problems for v in variants], quiet=quiet)
