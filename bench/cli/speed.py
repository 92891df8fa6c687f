"""``ikbench speed``: time per iteration against the Pinocchio floor."""

from __future__ import annotations

import argparse

from ikbench.bench.cli.options import add_plugin_argument
from ikbench.bench.measure.speed import format_speed_table, measure_speed, speed_report
from ikbench.methods import parse_method_spec


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``speed`` subcommand."""
    parser = sub.add_parser("speed", help="time per iteration against the Pinocchio floor")
    parser.add_argument("--method", action="append", default=None, metavar="SPEC")
    parser.add_argument("--repeat", type=int, default=5)
    add_plugin_argument(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    if args.method is None:  # spring_zeta and mink vs the floor, mink / spring_zeta medians
        print(speed_report(repeat=args.repeat))
        return 0
    variants = [parse_method_spec(s) for s in args.method]
    print(format_speed_table(measure_speed(variants, repeat=args.repeat)))
    return 0
