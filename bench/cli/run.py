"""``ikbench run``: methods on problem suites and files -> results.csv, run.json, the report.

This module parses the arguments and prints; the run itself is
:class:`ikbench.bench.run.pipeline.RunPipeline`'s steps. ``--problems FILE`` (repeatable)
runs the problems of a file, validated as a whole before anything runs. After the solves,
the best known optimum of every level the problems do not know is found on the same
workers (:mod:`ikbench.bench.run.reference_pass`); ``--no-reference`` skips that (the
``energy_ref_l{L}`` / ``energy_gap_l{L}`` columns then stay empty where the optimum is not
known by construction). The selection is recorded in ``selection.json`` before any solve,
so that ``--resume DIR`` alone completes the run (:mod:`ikbench.bench.cli.run_record`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from ikbench.bench.cli.options import (
    add_plugin_argument,
    add_problems_argument,
    add_selection_arguments,
    selection_of,
)
from ikbench.bench.cli.run_record import (
    UNSET_DEFAULTS,
    Settled,
    confirm_jobs,
    run_is_complete,
    settle_options,
)
from ikbench.bench.processes import interrupt_on_stop_signals
from ikbench.bench.results import read_results
from ikbench.bench.run.batch import RunInterrupted
from ikbench.bench.run.job import Attempts, Job
from ikbench.bench.run.pipeline import (
    DEFAULT_OUT,
    ReportOutcome,
    RunPipeline,
    RunSettings,
    check_output,
    paper_console_tables,
    plan,
)
from ikbench.bench.run.plan import TIMING_REPEATS
from ikbench.bench.run.reference_pass import ReferencePass
from ikbench.bench.run.store import ResultStore
from ikbench.problems import DEFAULT_SUITES
from ikbench.problems.exceptions import IkBenchError
from ikbench.problems.reference_cache import cache_dir
from ikbench.problems.suites import DEFAULT_SIZE


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``run`` subcommand."""
    parser = sub.add_parser("run", help="run methods on problem suites and write results.csv")
    add_selection_arguments(
        parser, f"suite to run (repeatable); default: {', '.join(DEFAULT_SUITES)}"
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no tables")
    parser.add_argument(
        "--workers", type=int, default=None, metavar="N", help="run solves in N local processes"
    )
    parser.add_argument(
        "--dask",
        default=None,
        metavar="ADDRESS",
        help="run solves on the Dask scheduler at ADDRESS ('local': a LocalCluster on "
        "127.0.0.1 with --workers workers, default 2)",
    )
    parser.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="complete the run in DIR with the selection recorded in DIR/selection.json, "
        "skipping the solves in its results.jsonl; writes into DIR",
    )
    parser.add_argument(
        "--retry-errors",
        action="store_true",
        help="with --resume: run the solves recorded as 'error' again",
    )
    parser.add_argument(
        "--budget-ms",
        type=float,
        default=None,
        metavar="MS",
        help="solve again from seeded random configurations until the evaluator confirms "
        "success or MS ms of solve time are spent",
    )
    parser.add_argument(
        "--restarts",
        type=int,
        default=0,
        metavar="N",
        help="at most N starts after the first (without --budget-ms: exactly a count, so "
        "rows do not depend on timing)",
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=None,
        metavar="N",
        help="time every job faster than 10 ms N times (median and spread in the row); "
        "default by --size: quick 1, standard 3, full 1",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="per-solve wall-time limit; a solve over it is recorded as 'timeout' (runs "
        "solves in worker processes)",
    )
    add_plugin_argument(parser)
    parser.add_argument(
        "--no-report", action="store_true", help="do not write summary.csv and report.html"
    )
    add_problems_argument(parser, "to run")
    parser.add_argument(
        "--no-reference",
        action="store_true",
        help="skip the SciPy reference solutions (optimality gap columns stay empty)",
    )
    parser.add_argument(
        "--reference",
        dest="no_reference",
        action="store_false",
        help="with --resume: run the reference pass of a run recorded with --no-reference",
    )
    parser.set_defaults(handler=main, **UNSET_DEFAULTS)


def attempts(args: argparse.Namespace) -> Attempts:
    """Restarts, budget and timing repeats from the arguments (validated)."""
    budget, restarts = getattr(args, "budget_ms", None), getattr(args, "restarts", 0)
    repeat = getattr(args, "repeat", None)
    if budget is not None and not (budget > 0 and math.isfinite(budget)):
        message = f"--budget-ms must be a positive, finite number of milliseconds, got {budget}"
        raise IkBenchError(message)
    if restarts < 0:
        raise IkBenchError(f"--restarts must be >= 0, got {restarts}")
    if repeat is not None and repeat < 1:
        raise IkBenchError(f"--repeat must be >= 1, got {repeat}")
    size = getattr(args, "size", DEFAULT_SIZE)
    repeat = TIMING_REPEATS[size] if repeat is None else repeat
    return Attempts(None if budget is None else budget / 1e3, restarts, repeat)


def run_settings(args: argparse.Namespace) -> RunSettings:
    """RunSettings from the arguments (``--resume DIR`` is the output directory)."""
    return RunSettings(
        out_dir=args.resume if args.resume is not None else args.out,
        workers=args.workers,
        dask=args.dask,
        time_limit_s=args.time_limit,
        resume=args.resume is not None,
        retry_errors=args.retry_errors,
        quiet=args.quiet,
        plugins=tuple(args.plugin or ()),
        references=not args.no_reference,
        report=not args.no_report,
    )


def print_paper_tables(results: pd.DataFrame) -> None:
    """The paper's console tables (:func:`ikbench.bench.run.pipeline.paper_console_tables`)."""
    for title, text in paper_console_tables(results):
        print(f"\n{title}\n{text}" if title else f"\n{text}")


def print_references(done: ReferencePass | None, quiet: bool, run_wall_s: float) -> None:
    """What the reference pass did (unless ``quiet``), and every failed reference."""
    if done is None:
        return
    if done.problems and not quiet:
        share = done.metadata(run_wall_s)["reference_share_of_wall"]
        stored = f", {done.stored} from this run's store" if done.stored else ""
        print(
            f"references: {done.problems} problems ({done.cached} from the cache{stored}), "
            f"{done.polished} verified finals polished, {done.wall_time_s:.1f} s "
            f"({100 * share:.0f} % of the run's wall time; the default suites' SciPy "
            f"references ship with ikbench, others are cached under {cache_dir()})",
            file=sys.stderr,
        )
    for failure in done.failed:
        print(f"ikbench: the reference of {failure} failed; its gaps are NaN", file=sys.stderr)


def print_report(report: ReportOutcome, csv: Path, quiet: bool) -> None:
    """Where the report went, or why it failed and how to rebuild it."""
    if report.error:
        print(report.error, end="", file=sys.stderr)
        print(
            f"ikbench: error: the report failed; results.csv is kept, rebuild with "
            f"'ikbench report {csv}'",
            file=sys.stderr,
        )
    elif report.html is not None and not quiet:
        print(f"wrote {report.summary} and {report.html}")


def main(args: argparse.Namespace) -> int:
    """Exit status 0, 1 when the report or a reference failed (results.csv is kept), 2 on
    bad input (also a resume whose options change the jobs of the recorded run), 130 after
    Ctrl-C, SIGTERM or SIGHUP (every finished solve is kept in the store; the worker
    processes are stopped)."""
    if args.retry_errors and args.resume is None:
        raise IkBenchError("--retry-errors needs --resume DIR")
    if args.resume is not None:
        ResultStore.check(args.resume, resume=True)
    settled = settle_options(args)
    settings = run_settings(args)
    check_output(settings.out_dir)
    with RunPipeline(settings) as pipeline:
        chosen = selection_of(args)
        chosen.check()  # the selection's errors first, then the attempts'
        jobs = plan(chosen, attempts(args))
        pipeline.discard_old_rows()
        record = confirm_jobs(settled, args, jobs)
        if run_is_complete(settled, jobs, retry_errors=settings.retry_errors):
            print(complete_message(settled, len(jobs)), file=sys.stderr)
            return 0
        try:
            with interrupt_on_stop_signals():
                return run_steps(pipeline, jobs, args, record.selection_id if record else "")
        except RunInterrupted as interrupted:
            print(f"\nikbench: {interrupted}", file=sys.stderr)
            raise SystemExit(130) from None


def run_steps(
    pipeline: RunPipeline, jobs: Sequence[Job], args: argparse.Namespace, record: str
) -> int:
    """The pipeline's steps after the plan, with what each prints; the exit status."""
    pipeline.solve(jobs)
    done = pipeline.find_references()
    print_references(done, args.quiet, float(pipeline.execution.get("execution_wall_s", 0.0)))
    if "timing_warning" in pipeline.execution:
        print(f"ikbench: warning: {pipeline.execution['timing_warning']}", file=sys.stderr)
    path = pipeline.write_results(seed=args.seed, count=args.count, selection_id=record)
    if not args.quiet:
        print(f"wrote {path} ({len(pipeline.solves)} solves)")
        if "paper" in {job.suite for job in jobs}:
            print_paper_tables(read_results(path))
    report = pipeline.write_report()
    print_report(report, path, args.quiet)
    references_complete = done is None or not done.failed
    return 0 if report.ok and references_complete else 1


def complete_message(settled: Settled, jobs: int) -> str:
    """What a resume of a finished run says."""
    return (
        f"ikbench: the run in {settled.resume} is complete: all {jobs} solves are stored and "
        "its run.json written; nothing to solve (--retry-errors runs its error rows again)"
    )
