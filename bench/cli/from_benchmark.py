"""``ikbench from-benchmark JSON --out DIR``: a saved pytest-benchmark run as results.csv
(:mod:`ikbench.bench.measure.from_benchmark`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ikbench.bench.measure.from_benchmark import convert
from ikbench.bench.results import read_results


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``from-benchmark`` subcommand."""
    parser = sub.add_parser(
        "from-benchmark", help="turn a saved pytest-benchmark JSON into results.csv"
    )
    parser.add_argument("json", type=Path, help="file written by --benchmark-json/--autosave")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--include-per-iteration",
        action="store_true",
        help="also add the per-iteration benchmarks (paper/singular) as rows",
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Convert and say where the CSV went."""
    kinds = ("solve", "per_iteration") if args.include_per_iteration else ("solve",)
    path = convert(args.json, args.out, kinds)
    print(f"wrote {path} ({len(read_results(path))} benchmarked solves)")
    return 0
