"""``ikbench run``: methods on problem suites and files -> results.csv, run.json, the report.

``--problems FILE`` (repeatable) runs the problems of a file, validated as a whole before
anything runs. After the solves, the best known optimum of every level the problems do not
know is found on the same workers (:mod:`ikbench.bench.run.references`); ``--no-reference``
skips that (the ``energy_ref_l{L}`` / ``energy_gap_l{L}`` columns then stay empty where the
optimum is not known by construction). The selection is recorded in ``selection.json``
before any solve, so that ``--resume DIR`` alone completes the run
(:mod:`ikbench.bench.cli.run_record`).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import traceback
from pathlib import Path

import pandas as pd

from ikbench.bench.cli.options import add_plugin_argument, add_selection_arguments
from ikbench.bench.cli.run_record import (
    UNSET_DEFAULTS,
    Settled,
    confirm_jobs,
    run_is_complete,
    settle_options,
)
from ikbench.bench.processes import interrupt_on_stop_signals
from ikbench.bench.report.applicable import not_applicable_note
from ikbench.bench.report.page import rebuild_report
from ikbench.bench.report.paper_sections import paper_family
from ikbench.bench.report.paper_tables import (
    alpha_sweep,
    format_iteration_frame,
    format_table2,
    methods_on_paper_tests,
    singular_table,
    table2,
)
from ikbench.bench.results import read_results, row_environments, write_results
from ikbench.bench.run.batch import BatchOptions, run_batch
from ikbench.bench.run.executors import Executor, make_executor
from ikbench.bench.run.job import Attempts, Job
from ikbench.bench.run.metadata import run_metadata, write_metadata
from ikbench.bench.run.plan import TIMING_REPEATS, Selection, plan_jobs
from ikbench.bench.run.references import complete_references
from ikbench.bench.run.solve import Solve
from ikbench.bench.run.store import ResultStore
from ikbench.problems import DEFAULT_SUITES
from ikbench.problems.exceptions import IkBenchError
from ikbench.problems.reference_cache import cache_dir
from ikbench.problems.suites import DEFAULT_SIZE

DEFAULT_OUT = Path("reports/latest")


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
    parser.add_argument(
        "--problems",
        action="append",
        type=Path,
        default=None,
        metavar="FILE",
        help="problem file (YAML/JSON, docs/problems.md) to run (repeatable); "
        "without --suite only the files run",
    )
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


def selection(args: argparse.Namespace) -> Selection:
    """The run's :class:`Selection` from the arguments."""
    return Selection(
        suites=args.suite,
        files=tuple(getattr(args, "problems", None) or ()),
        count=args.count,
        seed=args.seed,
        robots=getattr(args, "robot", None),
        size=getattr(args, "size", DEFAULT_SIZE),
        methods=args.method,
    )


def jobs_of(args: argparse.Namespace) -> list[Job]:
    """The jobs ``args`` name: problems of the files and suites times the ``--method``
    variants (default: each suite's).

    Raises:
        IkBenchError: a bad selection, found before any problem is built or solved.
    """
    chosen = selection(args)
    chosen.check()
    job_attempts = attempts(args)
    return plan_jobs(chosen.problems(), args.method, job_attempts)


def fill_references(
    args: argparse.Namespace, solves: list[Solve], executor: Executor, execution: dict
) -> bool:
    """The best known optima into the rows (unless ``--no-reference``), on the run's
    workers; its wall time and share go into ``execution`` (run.json) and are printed.
    Returns whether every reference was computed (a failed one leaves its problem's
    references NaN, says why in ``energy_ref_source_l{L}`` and is printed).

    Raises:
        SystemExit: 130 after Ctrl-C, SIGTERM or SIGHUP; the solves are kept in the store
            for ``--resume``.
    """
    if args.no_reference:
        return True
    try:
        done = complete_references(solves, executor, quiet=args.quiet)
    except KeyboardInterrupt:
        print(
            f"\nikbench: interrupted in the reference pass; every solve is saved in "
            f"{args.out}; finish with: ikbench run ... --resume {args.out}",
            file=sys.stderr,
        )
        raise SystemExit(130) from None
    execution.update(done.metadata(float(execution.get("execution_wall_s", 0.0))))
    if done.problems and not args.quiet:
        share = execution["reference_share_of_wall"]
        print(
            f"references: {done.problems} problems ({done.cached} from the cache), "
            f"{done.polished} verified finals polished, {done.wall_time_s:.1f} s "
            f"({100 * share:.0f} % of the run's wall time; the default suites' SciPy "
            f"references ship with ikbench, others are cached under {cache_dir()})",
            file=sys.stderr,
        )
    for failure in done.failed:
        print(f"ikbench: the reference of {failure} failed; its gaps are NaN", file=sys.stderr)
    return not done.failed


def attempts(args: argparse.Namespace) -> Attempts:
    """Restarts, budget and timing repeats from the arguments (validated)."""
    budget, restarts = getattr(args, "budget_ms", None), getattr(args, "restarts", 0)
    repeat = getattr(args, "repeat", None)
    if budget is not None and not (budget > 0 and math.isfinite(budget)):
        raise IkBenchError(f"--budget-ms must be a positive number of milliseconds, got {budget}")
    if restarts < 0:
        raise IkBenchError(f"--restarts must be >= 0, got {restarts}")
    if repeat is not None and repeat < 1:
        raise IkBenchError(f"--repeat must be >= 1, got {repeat}")
    size = getattr(args, "size", DEFAULT_SIZE)
    repeat = TIMING_REPEATS[size] if repeat is None else repeat
    return Attempts(None if budget is None else budget / 1e3, restarts, repeat)


def batch_options(args: argparse.Namespace) -> BatchOptions:
    """BatchOptions from the arguments (``--resume DIR`` sets the output)."""
    if args.resume is not None:
        args.out = args.resume
    return BatchOptions(
        out_dir=args.out,
        workers=args.workers,
        dask=args.dask,
        time_limit_s=args.time_limit,
        resume=args.resume is not None,
        quiet=args.quiet,
        plugins=tuple(args.plugin or ()),
        retry_errors=args.retry_errors,
    )


def print_paper_tables(results: pd.DataFrame) -> None:
    """Table 2 side by side with the paper, the alpha sweep, and the singular test, from the
    applicable rows; then the methods whose paper rows were ``not_applicable``."""
    print("\nTable 2: iterations to convergence (paper vs ours; n/c = not converged in the cap)")
    print(format_table2(table2(results)))
    methods = methods_on_paper_tests(results)
    if not methods.empty:
        print("\nAll methods on Tests 1-4: iterations to convergence (n/c = not converged)")
        shown = format_iteration_frame(methods.drop(columns="median wall time [ms]"))
        shown["median wall time [ms]"] = methods["median wall time [ms]"].map("{:.3f}".format)
        print(shown.to_string())
    sweep = alpha_sweep(results)
    if not sweep.empty:
        print("\nMultiplier method, iterations vs alpha (n/c = not converged within the cap)")
        print(format_iteration_frame(sweep).to_string())
    singular = singular_table(results)
    if not singular.empty:
        print("\nSingular test (Eq. 42-43): final V1 vs the true minimum V1* (mm^2)")
        formats = {"V1": "{:.1f}".format, "V1*": "{:.1f}".format, "V1/V1*": "{:.4f}".format}
        print(singular.to_string(index=False, formatters=formats))
    note = not_applicable_note(paper_family(results))
    if note:
        print(f"\n{note}")


def write_run_report(args: argparse.Namespace) -> bool:
    """summary.csv and report.html from the run's results.csv, unless ``--no-report``;
    whether that succeeded.

    The report is built from the CSV just written (as ``ikbench report`` would), so both
    give the same page. A failure here never loses the run: results.csv is kept, and the
    message says how to rebuild the report from it.

    Raises:
        SystemExit: 130 after Ctrl-C, SIGTERM or SIGHUP (results.csv is kept).
    """
    if args.no_report:
        return True
    out = Path(args.out)
    rebuild = f"'ikbench report {out / 'results.csv'}'"
    try:
        summary, html = rebuild_report(out / "results.csv", out, max(1, args.workers or 1))
    except KeyboardInterrupt:
        print(f"\nikbench: interrupted in the report; rebuild it with {rebuild}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception:
        traceback.print_exc()
        print(
            f"ikbench: error: the report failed; results.csv is kept, rebuild with {rebuild}",
            file=sys.stderr,
        )
        return False
    if not args.quiet:
        print(f"wrote {summary} and {html}")
    return True


def check_output(out: Path) -> None:
    """Refuse an output directory that cannot be created or written, before any work."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise IkBenchError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None


def write_outputs(
    args: argparse.Namespace, solves: list[Solve], suites: list[str], execution: dict
) -> bool:
    """results.csv, run.json, the terminal tables, then summary.csv and report.html;
    whether every step succeeded."""
    rows = [s.row for s in solves]
    path = write_results(rows, args.out)
    environments = row_environments(rows)
    meta = run_metadata(environments, suites=suites, seed=args.seed, count=args.count, **execution)
    write_metadata(args.out, meta)
    if not args.quiet:
        print(f"wrote {path} ({len(solves)} solves)")
        if "paper" in suites:
            print_paper_tables(read_results(path))
    return write_run_report(args)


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
    options = batch_options(args)
    check_output(options.out_dir)
    executor = make_executor(
        workers=options.workers,
        dask=options.dask,
        time_limit_s=options.time_limit_s,
        plugins=options.plugins,
    )
    jobs = jobs_of(args)
    if not options.resume:
        ResultStore(options.out_dir).close()  # no old rows beside the new record
    record = confirm_jobs(settled, args, jobs)
    if run_is_complete(settled, jobs, retry_errors=options.retry_errors):
        print(complete_message(settled, len(jobs)), file=sys.stderr)
        return 0
    with interrupt_on_stop_signals():
        solves, execution = run_batch(jobs, options, executor)
        if record is not None:
            execution["selection_id"] = record.selection_id
        references_complete = fill_references(args, solves, executor, execution)
        if "timing_warning" in execution:
            print(f"ikbench: warning: {execution['timing_warning']}", file=sys.stderr)
        suites = list(dict.fromkeys(job.suite for job in jobs))
        reported = write_outputs(args, solves, suites, execution)
    return 0 if reported and references_complete else 1


def complete_message(settled: Settled, jobs: int) -> str:
    """What a resume of a finished run says."""
    return (
        f"ikbench: the run in {settled.resume} is complete: all {jobs} solves are stored and "
        "its run.json written; nothing to solve (--retry-errors runs its error rows again)"
    )
