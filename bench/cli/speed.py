"""``ikbench speed``: time per iteration against the Pinocchio floor."""

from __future__ import annotations

import argparse

from ikbench.bench.cli.options import add_plugin_argument
from ikbench.bench.measure.speed import (
    PEER_COUNT,
    PEER_ROBOTS,
    PEER_SUITE,
    format_speed_table,
    measure_speed,
    peer_problems,
    peer_speed_table,
    speed_report,
)
from ikbench.methods import parse_method_spec


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``speed`` subcommand."""
    parser = sub.add_parser("speed", help="time per iteration against the Pinocchio floor")
    parser.add_argument("--method", action="append", default=None, metavar="SPEC")
    parser.add_argument("--repeat", type=int, default=5)
    add_plugin_argument(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    if args.method is None:  # vs the floor, mink / spring_zeta medians, the peers
        print(speed_report(repeat=args.repeat))
        return 0
    variants = [parse_method_spec(s) for s in args.method]
    figures = measure_speed(variants, repeat=args.repeat)
    if figures:
        print(format_speed_table(figures))
    print(f"\nOn {PEER_SUITE!r}, {PEER_COUNT} problems on each of {', '.join(PEER_ROBOTS)}")
    print(peer_speed_table(variants, peer_problems(), repeat=min(args.repeat, 3)))
    return 0
