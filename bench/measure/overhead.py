"""Harness overhead: what the harness adds to a method's own measured time per solve.

For each solve, the harness time is what the process that ran it spent on the job
(:attr:`~ikbench.bench.run.executors.Executor.harness_time_s`: the prepared solver's look-up,
its build once per method variant and structure in each process, the solve, the common
evaluator, the row), plus its share of the store's write here (the rows that finish
together are written at once); with workers, the pickling and the pipe
are left out (they show in the elapsed time). The method's own time is the
row's ``wall_time_s`` (perf_counter around ``solve`` alone; times its ``timing_runs`` for a job
timed again, whose row has the median run). The overhead is
``sum(harness) / sum(method) - 1`` over the solves; the median of the per-solve ratios is
given too, since many quick solves weigh little in the sum. The harness's own time per
solve leaves out the methods' set-up as well (the rows' ``prepare_time_s``: prepared once
per method variant and structure in each process, or a per-solve method's ``prepare``).
"""

from __future__ import annotations

import heapq
import math
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ikbench.bench.run.batch import progress_bar
from ikbench.bench.run.executors import Executor
from ikbench.bench.run.job import Job, solver_key
from ikbench.bench.run.store import ResultStore


@dataclass(frozen=True)
class OverheadFigure:
    """Harness overhead of one executor on one set of jobs.

    Attributes:
        executor: Executor name.
        workers: Worker count.
        solves: Number of solves.
        method_s: Sum of the methods' own wall times, s.
        harness_s: Sum of the per-solve harness times, s.
        elapsed_s: Wall time of the whole run, s.
        median_ratio: Median over solves of harness time / method time.
        prepare_s: Sum of the rows' ``prepare_time_s`` (set-up outside the timer: each
            prepared solver's build, once per method variant, structure and process, and
            the per-solve methods' ``prepare``), s; part of ``harness_s``.
        job_seconds: Each job's harness time (method, set-up and harness), s, in job order.
        ratios: Each solve's harness time / method time (solves with a method time).
    """

    executor: str
    workers: int
    solves: int
    method_s: float
    harness_s: float
    elapsed_s: float
    median_ratio: float
    prepare_s: float = 0.0
    job_seconds: tuple[float, ...] = field(default=(), repr=False, compare=False)
    ratios: tuple[float, ...] = field(default=(), repr=False, compare=False)

    @property
    def overhead(self) -> float:
        """Harness time / method time - 1, summed over the solves."""
        return self.harness_s / self.method_s - 1.0

    @property
    def harness_own_s(self) -> float:
        """What the harness adds beyond the methods' set-up and queries, s: harness - method
        - prepare time."""
        return self.harness_s - self.method_s - self.prepare_s

    @property
    def harness_per_solve_s(self) -> float:
        """What the harness adds per solve beyond the method's set-up and query, s:
        :attr:`harness_own_s` / solves."""
        return self.harness_own_s / max(1, self.solves)

    @property
    def harness_share(self) -> float:
        """:attr:`harness_own_s` as a fraction of the methods' own time (NaN without method
        time). Steadier than the µs per solve on a shared machine, whose speed changes both
        alike."""
        return self.harness_own_s / self.method_s if self.method_s > 0 else math.nan


def measure_overhead(
    jobs: Sequence[Job], executor: Executor, *, quiet: bool = True, description: str = "solves"
) -> OverheadFigure:
    """Run ``jobs`` on ``executor`` with a throw-away store; the harness overhead. A
    progress bar on stderr unless ``quiet`` (its updates fall outside each solve's
    harness time, inside the elapsed time)."""
    harness: dict[int, float] = {}
    method: dict[int, float] = {}
    prepare = 0.0
    with (
        tempfile.TemporaryDirectory() as tmp,
        ResultStore(Path(tmp)) as store,
        progress_bar(len(jobs), quiet=quiet, description=description) as bar,
    ):
        start = time.perf_counter()
        for batch in executor.batches(jobs):
            before = time.perf_counter()  # the rows that finished together, in one write
            store.extend([s.row for _, s in batch], [s.encoded for _, s in batch])
            stored = (time.perf_counter() - before) / len(batch)  # each row's share
            for index, solve in batch:
                harness[index] = executor.harness_time_s[index] + stored
                # a job timed again (--repeat) ran its solve timing_runs times: all method time
                runs = int(solve.row.get("timing_runs", 1))
                method[index] = float(solve.row["wall_time_s"]) * runs
                prepared = float(solve.row.get("prepare_time_s", math.nan))
                prepare += 0.0 if math.isnan(prepared) else prepared
            bar.update(len(batch))
        elapsed = time.perf_counter() - start
    h, m = np.array(list(harness.values())), np.array([method[i] for i in harness])
    ratios = h[m > 0] / m[m > 0]
    return OverheadFigure(
        executor.name,
        executor.workers,
        len(h),
        float(m.sum()),
        float(h.sum()),
        elapsed,
        float(np.median(ratios)) if ratios.size else float("nan"),
        float(prepare),
        tuple(harness.get(i, 0.0) for i in range(len(jobs))),
        tuple(ratios.tolist()),
    )


def split_by_solver(jobs: Sequence[Job], seconds: Sequence[float], parts: int) -> list[list[int]]:
    """The job indices cut into ``parts`` lists of whole solver groups (a method variant
    and structure, :func:`~ikbench.bench.run.job.solver_key`), balanced by ``seconds``
    (each job's measured time): the longest group first into the part with the least so
    far (each part then prepares only its own groups, as a worker keeps to its group)."""
    groups: dict[object, list[int]] = {}
    for index, job in enumerate(jobs):
        groups.setdefault(solver_key(job), []).append(index)
    loads = [(0.0, part) for part in range(parts)]
    split: list[list[int]] = [[] for _ in range(parts)]
    by_time = sorted(groups.values(), key=lambda g: -sum(seconds[i] for i in g))
    for group in by_time:
        load, part = heapq.heappop(loads)
        split[part] += group
        heapq.heappush(loads, (load + sum(seconds[i] for i in group), part))
    return [sorted(part) for part in split]


def combined(figures: Sequence[OverheadFigure], elapsed_s: float) -> OverheadFigure:
    """One figure of ``figures`` measured at once in separate processes (sums, and the
    median of every solve's ratio), over ``elapsed_s`` of wall time."""
    ratios = [r for f in figures for r in f.ratios]
    return OverheadFigure(
        "independent",
        len(figures),
        sum(f.solves for f in figures),
        sum(f.method_s for f in figures),
        sum(f.harness_s for f in figures),
        elapsed_s,
        float(np.median(ratios)) if ratios else float("nan"),
        sum(f.prepare_s for f in figures),
        (),
        tuple(ratios),
    )


def format_overhead_table(figures: Sequence[OverheadFigure]) -> str:
    """One line per executor: solves, method, harness and prepare seconds, overhead in
    percent, the harness's own µs per solve (:attr:`OverheadFigure.harness_per_solve_s`)
    and its share of the methods' own time (:attr:`OverheadFigure.harness_share`)."""
    frame = pd.DataFrame(
        {
            "executor": [f.executor for f in figures],
            "workers": [f.workers for f in figures],
            "solves": [f.solves for f in figures],
            "method_s": [f.method_s for f in figures],
            "harness_s": [f.harness_s for f in figures],
            "prepare_s": [f.prepare_s for f in figures],
            "elapsed_s": [f.elapsed_s for f in figures],
            "overhead_%": [100 * f.overhead for f in figures],
            "harness_us_per_solve": [1e6 * f.harness_per_solve_s for f in figures],
            "harness_%_of_method": [100 * f.harness_share for f in figures],
            "median_solve_overhead_%": [100 * (f.median_ratio - 1) for f in figures],
        }
    )
    return frame.to_string(index=False, float_format=lambda v: f"{v:.3f}")
