"""CLI pieces for problem files and reference solutions.

``ikbench run --problems FILE`` (repeatable) runs the problems of a file, validated as a
whole before anything runs; ``ikbench run --no-reference`` skips the SciPy reference
solutions (the ``energy_ref_l{L}`` / ``energy_gap_l{L}`` columns then stay empty where the
optimum is not known by construction); ``ikbench export --suite NAME [--count N --seed S]
--out FILE`` writes built-in suites in the problem file format.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from problems import DEFAULT_SUITES, Problem, build_suite
from problems.files import dump_problems, load_problems
from problems.reference import cache_dir, needs_reference, with_reference


def add_problem_arguments(run_p: argparse.ArgumentParser) -> None:
    """``--problems FILE`` and ``--no-reference`` on the ``run`` subparser."""
    run_p.add_argument(
        "--problems",
        action="append",
        type=Path,
        default=None,
        metavar="FILE",
        help="problem file (YAML/JSON, docs/problems.md) to run (repeatable); "
        "without --suite only the files run",
    )
    run_p.add_argument(
        "--no-reference",
        action="store_true",
        help="skip the SciPy reference solutions (optimality gap columns stay empty)",
    )


def file_problems(args: argparse.Namespace) -> list[tuple[str, Problem]]:
    """(``file:NAME``, problem) pairs of every ``--problems`` file; all files validated first."""
    loaded = [(path, load_problems(path)) for path in getattr(args, "problems", None) or []]
    return [(f"file:{path.name}", p) for path, problems in loaded for p in problems]


def attach_references(
    args: argparse.Namespace, problems: list[tuple[str, Problem]]
) -> list[tuple[str, Problem]]:
    """Problems with their cached or freshly computed reference energies.

    Only for ``ikbench run`` (whose parser defines ``--no-reference``); other callers of
    ``collect_problems`` (e.g. overhead measurements) get the problems unchanged.
    """
    if getattr(args, "no_reference", True):
        return problems
    missing = sum(needs_reference(p) for _, p in problems)
    if missing and not getattr(args, "quiet", False):
        print(f"references: {missing} problems (cached under {cache_dir()})", file=sys.stderr)
    return [(suite, with_reference(p)) for suite, p in problems]


def add_export_parser(sub: argparse._SubParsersAction) -> None:
    """The ``export`` subcommand."""
    export_p = sub.add_parser("export", help="write built-in suites as a problem file")
    export_p.add_argument(
        "--suite",
        action="append",
        default=None,
        help=f"suite to export (repeatable); default: {', '.join(DEFAULT_SUITES)}",
    )
    export_p.add_argument("--count", type=int, default=None, help="problems per generated suite")
    export_p.add_argument("--seed", type=int, default=None, help="seed of generated suites")
    export_p.add_argument(
        "--out", type=Path, required=True, help="output file (.json: JSON, else YAML)"
    )


def cmd_export(args: argparse.Namespace) -> int:
    """Write the named suites to ``--out``."""
    problems = [
        p
        for suite in args.suite or DEFAULT_SUITES
        for p in build_suite(suite, args.count, args.seed)
    ]
    path = dump_problems(problems, args.out)
    print(f"wrote {path} ({len(problems)} problems)")
    return 0
