"""``ikbench compare RUN_A RUN_B``: what changed between two runs, regressions flagged."""

from __future__ import annotations

import argparse
from pathlib import Path

from ikbench.bench.report.compare import (
    ALL_ROBOTS,
    IMPROVEMENT,
    REGRESSION,
    TIME_THRESHOLD,
    compare_section,
    display_table,
    load_and_compare,
)
from ikbench.bench.report.page import render_page
from ikbench.problems.exceptions import IkBenchError


def results_path(run: Path) -> Path:
    """``run`` itself if it is a file, else ``run/results.csv``."""
    path = Path(run)
    path = path / "results.csv" if path.is_dir() else path
    if not path.is_file():
        raise IkBenchError(f"no results file at {run} (a run directory or a results.csv)")
    return path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``compare`` subcommand."""
    parser = sub.add_parser(
        "compare",
        help="compare two runs (directories or results.csv files): success and time changes",
    )
    parser.add_argument("run_a", type=Path, metavar="RUN_A", help="the baseline run")
    parser.add_argument("run_b", type=Path, metavar="RUN_B", help="the run to judge")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="directory of compare.html and compare.csv (default: RUN_B's directory)",
    )
    parser.add_argument(
        "--time-threshold",
        type=float,
        default=TIME_THRESHOLD,
        metavar="RATIO",
        help=f"flag a slow-down only beyond this median ratio (default {TIME_THRESHOLD:g})",
    )
    parser.add_argument(
        "--fail-on-regression",
        action="store_true",
        help="exit with status 1 when a regression is flagged (for CI)",
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Print the change table, write compare.html and compare.csv; 1 on a flagged
    regression with ``--fail-on-regression``."""
    if not args.time_threshold >= 1:
        raise IkBenchError(f"--time-threshold must be >= 1, got {args.time_threshold}")
    path_a, path_b = results_path(args.run_a), results_path(args.run_b)
    changes = load_and_compare(path_a, path_b, args.time_threshold)
    out = args.out if args.out is not None else path_b.parent
    out.mkdir(parents=True, exist_ok=True)
    shown = display_table(changes)
    flagged = shown["verdict"].isin([REGRESSION, IMPROVEMENT]) if len(shown) else []
    brief = shown[(shown["robot"] == ALL_ROBOTS) | flagged] if len(shown) else shown
    brief = brief if len(brief) else shown
    print("per method × family over all robots, and every flagged group (all in compare.csv):")
    print(brief.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    changes.to_csv(out / "compare.csv", index=False)
    section = compare_section(changes, str(path_a), str(path_b))
    html = render_page(
        "ikbench compare", f"A = {path_a}, B = {path_b}", [section], f"{path_a} and {path_b}"
    )
    (out / "compare.html").write_text(html, encoding="utf-8")
    regressions = int((changes.get("verdict", []) == REGRESSION).sum()) if len(changes) else 0
    print(f"{regressions} regression(s); wrote {out / 'compare.html'} and {out / 'compare.csv'}")
    return 1 if args.fail_on_regression and regressions else 0
