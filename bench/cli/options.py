"""Options several ``ikbench`` commands share."""

from __future__ import annotations

import argparse
from pathlib import Path

from ikbench.bench.run.plan import Selection
from ikbench.methods import load_plugins
from ikbench.methods.framework.plugins import ENTRY_POINT_GROUP, ENV_VAR
from ikbench.problems.suites import DEFAULT_SIZE, SIZES


def add_plugin_argument(parser: argparse.ArgumentParser) -> None:
    """The repeatable ``--plugin MODULE`` option of a command that runs or lists methods."""
    parser.add_argument(
        "--plugin",
        action="append",
        default=None,
        metavar="MODULE",
        help=(
            "load methods from a plugin module: an importable name or a path to a .py file "
            f"(repeatable; also {ENV_VAR}, and entry points in the group {ENTRY_POINT_GROUP})"
        ),
    )


def add_problems_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """The repeatable ``--problems FILE`` option: problem files ``what`` (e.g. "to run")
    (without ``--suite``, only the files)."""
    parser.add_argument(
        "--problems",
        action="append",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"problem file (YAML/JSON, docs/problems.md) {what} (repeatable); "
        "without --suite only the files",
    )


def load_cli_plugins(args: argparse.Namespace) -> list[str]:
    """Load entry points, ``IKBENCH_PLUGINS`` and ``--plugin`` for commands that take it."""
    if not hasattr(args, "plugin"):
        return []
    return load_plugins(args.plugin or ())


def add_selection_arguments(parser: argparse.ArgumentParser, suites_help: str) -> None:
    """``--suite``, ``--method``, ``--count`` and ``--seed``: which jobs a command runs."""
    parser.add_argument("--suite", action="append", default=None, help=suites_help)
    parser.add_argument(
        "--method",
        action="append",
        default=None,
        metavar="SPEC",
        help="method variant 'name' or 'name:key=value,...' (repeatable); default: per suite",
    )
    parser.add_argument(
        "--count", type=int, default=None, help="problems per robot of each generated suite"
    )
    parser.add_argument("--seed", type=int, default=None, help="seed of generated suites")
    parser.add_argument(
        "--robot",
        action="append",
        default=None,
        metavar="NAME",
        help="only the problems on robot NAME (repeatable)",
    )
    parser.add_argument(
        "--size",
        choices=SIZES,
        default=DEFAULT_SIZE,
        help=f"problems per robot of the generated suites (default {DEFAULT_SIZE}): "
        + ", ".join(f"{s}" for s in SIZES),
    )


def selection_of(args: argparse.Namespace) -> Selection:
    """The :class:`Selection` of the arguments of :func:`add_selection_arguments` (and of
    ``--problems``, where a command has it)."""
    return Selection(
        suites=args.suite,
        files=tuple(getattr(args, "problems", None) or ()),
        count=args.count,
        seed=args.seed,
        robots=getattr(args, "robot", None),
        size=getattr(args, "size", DEFAULT_SIZE),
        methods=args.method,
    )
