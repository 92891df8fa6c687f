"""The ``ikbench`` command line: one module per command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ikbench.bench.cli import (
    compare,
    env,
    export,
    from_benchmark,
    listing,
    overhead,
    reference_data,
    report,
    run,
    speed,
)
from ikbench.bench.cli.options import load_cli_plugins
from ikbench.bench.results import ResultsFileError
from ikbench.problems.exceptions import IkBenchError

COMMANDS = (
    run,
    listing,
    speed,
    from_benchmark,
    overhead,
    report,
    compare,
    export,
    reference_data,
    env,
)


def parser() -> argparse.ArgumentParser:
    """The argument parser of every command (``ikbench`` alone means ``ikbench run``)."""
    parser = argparse.ArgumentParser(prog="ikbench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=False)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    arguments = parser()
    args = arguments.parse_args(argv)
    if args.command is None:
        args = arguments.parse_args(["run", *(argv or [])])
    try:
        load_cli_plugins(args)
        return args.handler(args)
    except (IkBenchError, ResultsFileError) as exc:
        print(f"ikbench: error: {exc}", file=sys.stderr)
        return 2
