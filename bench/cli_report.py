"""``ikbench report RESULTS.csv --out DIR`` and the report step at the end of ``ikbench run``."""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path

from bench.report import rebuild_report
from problems.exceptions import IkBenchError


def add_report_parser(sub: argparse._SubParsersAction) -> None:
    """The ``report`` subcommand."""
    parser = sub.add_parser(
        "report", help="rebuild summary.csv and report.html from a results.csv (no solver run)"
    )
    parser.add_argument("results", type=Path, metavar="RESULTS.csv", help="a results.csv")
    parser.add_argument(
        "--out", type=Path, default=None, help="output directory (default: the CSV's directory)"
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="processes rendering the figures (default 1)"
    )


def add_no_report_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-report`` for ``ikbench run``: write results.csv and run.json only."""
    parser.add_argument(
        "--no-report", action="store_true", help="do not write summary.csv and report.html"
    )


def cmd_report(args: argparse.Namespace) -> int:
    """Rebuild the reports of ``args.results`` into ``args.out``."""
    if not args.results.is_file():
        raise IkBenchError(f"no such results file: {args.results}")
    out = args.out if args.out is not None else args.results.parent
    if args.workers < 1:
        raise IkBenchError(f"--workers must be >= 1, got {args.workers}")
    summary, html = rebuild_report(args.results, out, args.workers)
    print(f"wrote {summary} and {html}")
    return 0


def write_run_report(args: argparse.Namespace) -> None:
    """summary.csv and report.html from the run's results.csv, unless ``--no-report``.

    The report is built from the CSV just written (as ``ikbench report`` would), so both
    give the same page. A failure here never loses the run: results.csv is kept, and the
    message says how to rebuild the report from it.
    """
    if getattr(args, "no_report", False):
        return
    out = Path(args.out)
    try:
        workers = max(1, int(getattr(args, "workers", None) or 1))
        summary, html = rebuild_report(out / "results.csv", out, workers)
    except Exception:
        traceback.print_exc()
        print(
            f"ikbench: error: the report failed; results.csv is kept, rebuild with "
            f"'ikbench report {out / 'results.csv'}'",
            file=sys.stderr,
        )
        return
    if not getattr(args, "quiet", False):
        print(f"wrote {summary} and {html}")
