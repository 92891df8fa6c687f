"""``ikbench overhead``: harness time per solve against the methods' own, serial and with
worker processes (:mod:`ikbench.bench.measure.overhead`)."""

from __future__ import annotations

import argparse

from ikbench.bench.cli.options import add_selection_arguments, selection_of
from ikbench.bench.measure.overhead import (
    OverheadFigure,
    format_overhead_table,
    measure_overhead,
)
from ikbench.bench.run.executors import Executor, SerialExecutor, make_executor
from ikbench.bench.run.job import Attempts
from ikbench.bench.run.pipeline import plan
from ikbench.problems.exceptions import IkBenchError


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``overhead`` subcommand."""
    parser = sub.add_parser(
        "overhead", help="harness time per solve vs the methods' own, serial and with workers"
    )
    add_selection_arguments(parser, "suite (repeatable)")
    parser.add_argument(
        "--workers", type=int, action="append", default=None, metavar="N",
        help="also measure N worker processes (repeatable; default: 2)",
    )  # fmt: skip
    parser.add_argument("--repeat", type=int, default=3, help="runs per executor (best kept)")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Print the harness overhead and the run time, serial and with each ``--workers`` count.

    Executors are measured in turn, ``--repeat`` times; the repeat with the least elapsed
    time of each is shown (the machine is shared and noisy).
    """
    if args.repeat < 1:
        raise IkBenchError(f"--repeat must be >= 1, got {args.repeat}")
    # every job is also timed --repeat times (below 10 ms), as it was when this command
    # shared ``ikbench run``'s reading of the arguments
    jobs = plan(selection_of(args), Attempts(repeat=args.repeat))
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
