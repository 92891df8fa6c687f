"""Harness overhead: what the harness adds to a method's own measured time per solve.

For each solve, the harness time runs from handing the job to the executor to having its
row appended to the store: method construction, the solve, the common evaluator, the row,
pickling and the pipe (worker processes), and the store append. The method's own time is the
row's ``wall_time_s`` (perf_counter around ``solve`` alone). The overhead is
``sum(harness) / sum(method) - 1`` over the solves; the median of the per-solve ratios is
given too, since many quick solves weigh little in the sum.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.executors import Executor
from bench.isolation import Job
from bench.store import ResultStore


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
    """

    executor: str
    workers: int
    solves: int
    method_s: float
    harness_s: float
    elapsed_s: float
    median_ratio: float

    @property
    def overhead(self) -> float:
        """Harness time / method time - 1, summed over the solves."""
        return self.harness_s / self.method_s - 1.0


def measure_overhead(jobs: Sequence[Job], executor: Executor) -> OverheadFigure:
    """Run ``jobs`` on ``executor`` with a throw-away store; the harness overhead."""
    harness: dict[int, float] = {}
    method: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(tmp)) as store:
        start = time.perf_counter()
        for index, solve in executor.solves(jobs):
            before = time.perf_counter()
            store.append(solve.row)
            harness[index] = executor.harness_time_s[index] + time.perf_counter() - before
            method[index] = float(solve.row["wall_time_s"])
        elapsed = time.perf_counter() - start
    h, m = np.array(list(harness.values())), np.array([method[i] for i in harness])
    return OverheadFigure(
        executor.name,
        executor.workers,
        len(h),
        float(m.sum()),
        float(h.sum()),
        elapsed,
        float(np.median(h / m)),
    )


def format_overhead_table(figures: Sequence[OverheadFigure]) -> str:
    """One line per executor: solves, method and harness seconds, overhead in percent."""
    frame = pd.DataFrame(
        {
            "executor": [f.executor for f in figures],
            "workers": [f.workers for f in figures],
            "solves": [f.solves for f in figures],
            "method_s": [f.method_s for f in figures],
            "harness_s": [f.harness_s for f in figures],
            "elapsed_s": [f.elapsed_s for f in figures],
            "overhead_%": [100 * f.overhead for f in figures],
            "median_solve_overhead_%": [100 * (f.median_ratio - 1) for f in figures],
        }
    )
    return frame.to_string(index=False, float_format=lambda v: f"{v:.3f}")


def add_overhead_parser(sub: Any) -> None:
    """The ``ikbench overhead`` sub-command."""
    parser = sub.add_parser(
        "overhead", help="harness time per solve vs the methods' own, serial and with workers"
    )
    parser.add_argument("--suite", action="append", default=None, help="suite (repeatable)")
    parser.add_argument("--method", action="append", default=None, metavar="SPEC")
    parser.add_argument("--count", type=int, default=None, help="problems per generated suite")
    parser.add_argument("--seed", type=int, default=None, help="seed of generated suites")
    parser.add_argument(
        "--workers", type=int, action="append", default=None, metavar="N",
        help="also measure N worker processes (repeatable; default: 2)",
    )  # fmt: skip
    parser.add_argument("--repeat", type=int, default=3, help="runs per executor (best kept)")


def cmd_overhead(args: Any) -> int:
    """Print the harness overhead and the run time, serial and with each ``--workers`` count.

    Executors are measured in turn, ``--repeat`` times; the repeat with the least elapsed
    time of each is shown (the machine is shared and noisy).
    """
    from bench.cli import collect_jobs, collect_problems
    from bench.executors import SerialExecutor, make_executor

    jobs = collect_jobs(args, collect_problems(args))
    counts = args.workers or [2]
    best: dict[int, OverheadFigure] = {}
    for _ in range(max(1, args.repeat)):
        executors: list[Executor] = [SerialExecutor(), *(make_executor(workers=n) for n in counts)]
        for position, executor in enumerate(executors):
            figure = measure_overhead(jobs, executor)
            if position not in best or figure.elapsed_s < best[position].elapsed_s:
                best[position] = figure
    figures = [best[i] for i in sorted(best)]
    print(format_overhead_table(figures))
    for figure in figures[1:]:
        share = figure.elapsed_s / figures[0].elapsed_s
        print(f"{figure.workers} workers: {100 * share:.0f}% of the serial wall time")
    return 0
