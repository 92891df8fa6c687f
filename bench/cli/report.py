"""``ikbench report RESULTS.csv --out DIR``: summary.csv and report.html from a CSV alone."""

from __future__ import annotations

import argparse
from pathlib import Path

from ikbench.bench.report.page import rebuild_report
from ikbench.problems.exceptions import IkBenchError


def add_parser(sub: argparse._SubParsersAction) -> None:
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
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Rebuild the reports of ``args.results`` into ``args.out``."""
    if not args.results.is_file():
        raise IkBenchError(f"no such results file: {args.results}")
    out = args.out if args.out is not None else args.results.parent
    if args.workers < 1:
        raise IkBenchError(f"--workers must be >= 1, got {args.workers}")
    summary, html = rebuild_report(args.results, out, args.workers)
    print(f"wrote {summary} and {html}")
    return 0
