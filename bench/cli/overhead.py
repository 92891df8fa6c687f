"""``ikbench overhead``: harness time per solve against the methods' own, serial and with
worker processes (:mod:`ikbench.bench.measure.overhead`)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable, Sequence

from ikbench.bench.cli.options import (
    add_plugin_argument,
    add_problems_argument,
    add_selection_arguments,
    selection_of,
)
from ikbench.bench.measure.overhead import (
    OverheadFigure,
    combined,
    format_overhead_table,
    measure_overhead,
    split_by_solver,
)
from ikbench.bench.processes import fork_context, process_pool
from ikbench.bench.run.executors import SerialExecutor, make_executor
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
    add_problems_argument(parser, "to measure on")
    add_plugin_argument(parser)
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
    """The arguments' selection; without ``--suite`` and ``--problems``,
    :data:`DEFAULT_SUITE` with :data:`DEFAULT_COUNT` problems per robot (unless ``--count``
    is given)."""
    if args.suite or getattr(args, "problems", None):
        return selection_of(args)
    count = DEFAULT_COUNT if args.count is None else args.count  # 0 is refused, not replaced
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


def _serial_part_in_child(part: list[int]) -> OverheadFigure:
    SOLVERS.clear()
    jobs = [_SERIAL_JOBS[i] for i in part]
    return measure_overhead(jobs, SerialExecutor(), quiet=True)


def independent_figure(
    jobs: Sequence[Job], processes: int, seconds: Sequence[float]
) -> OverheadFigure | None:
    """``processes`` serial runs at once, each in a process forked from this one (as each
    worker is), on its share of the solver groups (:func:`split_by_solver`, balanced by
    the serial run's times ``seconds``): the serial executor's work, split, with nothing
    between the processes (no parent handing out jobs, no rows crossing a pipe). Its
    elapsed time is what this machine gives that many processes on these jobs: the
    ceiling of the worker pool's figure (on a shared VM the methods themselves take
    longer when every core is busy). None without ``fork`` or without jobs."""
    if fork_context().get_start_method() != "fork":
        return None
    parts = [part for part in split_by_solver(jobs, seconds, processes) if part]
    if not parts:
        return None
    _SERIAL_JOBS[:] = jobs
    warm_rows(jobs)
    preload_imports(job.variant.name for job in jobs)
    try:
        with process_pool(len(parts)) as pool:
            begun = time.perf_counter()
            futures = [pool.submit(_serial_part_in_child, part) for part in parts]
            figures = [future.result() for future in futures]
            elapsed = time.perf_counter() - begun
    finally:
        _SERIAL_JOBS.clear()
    return combined(figures, elapsed)


def main(args: argparse.Namespace) -> int:
    """Print the harness overhead and the run time, serial and with each ``--workers`` count.

    Executors are measured in turn, ``--repeat`` times; the repeat with the least elapsed
    time of each is shown (the machine is shared and noisy). Every serial repeat runs in a
    process forked from this one, as each worker process is (:func:`serial_figure`), so
    that the elapsed times compare like with like. After each worker count, as many
    independent serial processes on a split of the same jobs (:func:`independent_figure`):
    what the machine itself gives that many processes, beside what the pool gets.
    Without ``--suite`` and ``--problems``, a small slice (:data:`DEFAULT_SUITE`,
    :data:`DEFAULT_COUNT` problems per robot). ``--plugin`` methods are measured as
    ``ikbench run`` runs them (their worker processes load the same plugins). Progress on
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
    best: dict[tuple[str, int], OverheadFigure] = {}

    def keep(figure: OverheadFigure, label: str) -> None:
        say(f"{label}: {figure.elapsed_s:.1f} s")
        key = (figure.executor, figure.workers)
        if key not in best or figure.elapsed_s < best[key].elapsed_s:
            best[key] = figure

    for run in range(1, max(1, args.repeat) + 1):
        label = f"run {run}/{args.repeat}"
        serial = serial_figure(jobs, quiet=args.quiet, description=f"{label}, serial")
        keep(serial, f"{label}, serial")
        for count in counts:
            executor = make_executor(workers=count, plugins=args.plugin or ())
            name = f"{executor.name} ({executor.workers} worker{'s' * (executor.workers > 1)})"
            described = f"{label}, {name}"
            figure = measure_overhead(jobs, executor, quiet=args.quiet, description=described)
            keep(figure, described)
            if count > 1:
                say(f"{label}, {count} independent serial processes")
                alone = independent_figure(jobs, count, serial.job_seconds)
                if alone is not None:
                    keep(alone, f"{label}, {count} independent serial processes")
    figures = list(best.values())
    print(format_overhead_table(figures))
    serial_s = best[("serial", 1)].elapsed_s
    for figure in figures[1:]:
        share = 100 * figure.elapsed_s / serial_s
        if figure.executor == "independent":
            print(
                f"{figure.workers} independent serial processes on a split of the same jobs: "
                f"{share:.0f}% of the serial wall time (what this machine gives "
                f"{figure.workers} processes, with no harness between them)"
            )
        else:
            print(f"{figure.workers} workers: {share:.0f}% of the serial wall time")
    return 0
