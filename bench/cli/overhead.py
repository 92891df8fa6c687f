"""``ikbench overhead``: harness time per solve against the methods' own, serial and with
worker processes (:mod:`ikbench.bench.measure.overhead`)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Sequence

from ikbench.bench.cli.options import add_selection_arguments, selection_of
from ikbench.bench.measure.overhead import (
    OverheadFigure,
    format_overhead_table,
    measure_overhead,
)
from ikbench.bench.processes import fork_context, process_pool
from ikbench.bench.run.executors import Executor, SerialExecutor, make_executor
from ikbench.bench.run.job import Attempts, Job
from ikbench.bench.run.pipeline import plan
from ikbench.bench.run.plan import Selection
from ikbench.bench.run.rows import warm_rows
from ikbench.bench.run.solve import SOLVERS
from ikbench.methods.framework.warmup import ensure_warm, preload_imports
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
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.set_defaults(handler=main)


# Without --suite: a slice that takes about a minute on 2 cores, not the whole default
# suite (which ran for about 20 minutes: every executor --repeat times).
DEFAULT_SUITE = "pose"
DEFAULT_COUNT = 20


def _selection(args: argparse.Namespace) -> Selection:
    """The arguments' selection; without ``--suite``, :data:`DEFAULT_SUITE` with
    :data:`DEFAULT_COUNT` problems per robot (unless ``--count`` is given)."""
    if args.suite:
        return selection_of(args)
    count = args.count or DEFAULT_COUNT
    return dataclasses.replace(selection_of(args), suites=[DEFAULT_SUITE], count=count)


def _progress(quiet: bool) -> Callable[[str], None]:
    """A function printing a line on stderr (nothing when ``quiet``)."""
    if quiet:
        return lambda line: None
    return lambda line: print(f"overhead: {line}", file=sys.stderr, flush=True)


_SERIAL_JOBS: list[Job] = []  # what the forked serial measurement inherits


def _serial_in_child(quiet: bool, description: str) -> OverheadFigure:
    SOLVERS.clear()
    return measure_overhead(_SERIAL_JOBS, SerialExecutor(), quiet=quiet, description=description)


def serial_figure(jobs: Sequence[Job], *, quiet: bool, description: str) -> OverheadFigure:
    """The serial executor's figure, measured in a process forked from this one (where
    processes fork): it starts from the state each worker process starts from, with
    nothing prepared and no per-process cache of this one's repeats (a foreign
    environment's process, a peer's robot), so that the serial and the worker runs
    compare like with like. Without ``fork``, here, with the prepared solvers dropped."""
    if fork_context().get_start_method() != "fork":
        SOLVERS.clear()
        return measure_overhead(jobs, SerialExecutor(), quiet=quiet, description=description)
    _SERIAL_JOBS[:] = jobs
    warm_rows(jobs)  # as workers
    preload_imports(job.variant.name for job in jobs)  # as the pool does before it forks
    try:
        with process_pool(1) as pool:
            return pool.submit(_serial_in_child, quiet, description).result()
    finally:
        _SERIAL_JOBS.clear()


def main(args: argparse.Namespace) -> int:
    """Print the harness overhead and the run time, serial and with each ``--workers`` count.

    Executors are measured in turn, ``--repeat`` times; the repeat with the least elapsed
    time of each is shown (the machine is shared and noisy). Every serial repeat runs in a
    process forked from this one, as each worker process is (:func:`serial_figure`), so
    that the elapsed times compare like with like. Without ``--suite``, a small
    slice (:data:`DEFAULT_SUITE`, :data:`DEFAULT_COUNT` problems per robot). Progress on
    stderr unless ``--quiet``.
    """
    if args.repeat < 1:
        raise IkBenchError(f"--repeat must be >= 1, got {args.repeat}")
    # every job is also timed --repeat times (below 10 ms), as it was when this command
    # shared ``ikbench run``'s reading of the arguments
    selection = _selection(args)
    jobs = plan(selection, Attempts(repeat=args.repeat))
    # the compiled kernels loaded here once, as a run loads them before it forks its
    # workers: every executor measured starts with them (the serial one, forked, too)
    ensure_warm()
    counts = args.workers or [2]
    say = _progress(args.quiet)
    say(f"{len(jobs)} solves ({', '.join(selection.suite_names)}), each executor {args.repeat}x")
    best: dict[int, OverheadFigure] = {}
    for run in range(1, max(1, args.repeat) + 1):
        executors: list[Executor] = [SerialExecutor(), *(make_executor(workers=n) for n in counts)]
        for position, executor in enumerate(executors):
            name = f"{executor.name} ({executor.workers} worker{'s' * (executor.workers > 1)})"
            label = f"run {run}/{args.repeat}, {name}"
            if executor.name == "serial":
                figure = serial_figure(jobs, quiet=args.quiet, description=label)
            else:
                figure = measure_overhead(jobs, executor, quiet=args.quiet, description=label)
            say(f"{label}: {figure.elapsed_s:.1f} s")
            if position not in best or figure.elapsed_s < best[position].elapsed_s:
                best[position] = figure
    figures = [best[i] for i in sorted(best)]
    print(format_overhead_table(figures))
    for figure in figures[1:]:
        share = figure.elapsed_s / figures[0].elapsed_s
        print(f"{figure.workers} workers: {100 * share:.0f}% of the serial wall time")
    return 0
