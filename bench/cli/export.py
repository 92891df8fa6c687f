"""``ikbench export --suite NAME [--count N --seed S] --out FILE``: built-in suites in the
problem file format (docs/problems.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ikbench.problems import DEFAULT_SUITES, build_suite, dump_problems
from ikbench.problems.suites import DEFAULT_SIZE, SIZES


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``export`` subcommand."""
    parser = sub.add_parser("export", help="write built-in suites as a problem file")
    parser.add_argument(
        "--suite",
        action="append",
        default=None,
        help=f"suite to export (repeatable); default: {', '.join(DEFAULT_SUITES)}",
    )
    parser.add_argument(
        "--count", type=int, default=None, help="problems per robot of each generated suite"
    )
    parser.add_argument("--size", choices=SIZES, default=DEFAULT_SIZE, help="run size")
    parser.add_argument("--seed", type=int, default=None, help="seed of generated suites")
    parser.add_argument(
        "--out", type=Path, required=True, help="output file (.json: JSON, else YAML)"
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Write the named suites to ``--out``."""
    problems = [
        p
        for suite in args.suite or DEFAULT_SUITES
        for p in build_suite(suite, args.count, args.seed, size=args.size)
    ]
    path = dump_problems(problems, args.out)
    print(f"wrote {path} ({len(problems)} problems)")
    return 0
