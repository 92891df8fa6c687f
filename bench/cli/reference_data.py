"""``ikbench reference-data``: solve the default suites' references and ship them as data.

Every problem of the default suites at sizes ``quick`` and ``standard`` whose optimum is
not known by construction gets its SciPy reference (from the user cache when it holds one,
else solved on ``--workers`` processes, never from the shipped file it rebuilds), written
to :data:`ikbench.problems.reference_data.DATA_PATH` (or ``--out``). ``make reference``
runs it before the reference run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ikbench.bench.run.batch import progress_bar
from ikbench.bench.run.executors import make_executor
from ikbench.bench.run.metadata import cpu_model
from ikbench.problems import DEFAULT_SUITES, Problem, build_suite
from ikbench.problems.reference_cache import reference_entry, reference_for
from ikbench.problems.reference_data import DATA_PATH, write_reference_data
from ikbench.problems.reference_solver import ReferenceSettings, needs_reference

SHIPPED_SIZES = ("quick", "standard")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``reference-data`` subcommand."""
    parser = sub.add_parser(
        "reference-data",
        help="solve the default suites' references and write the shipped data file",
    )
    parser.add_argument("--workers", type=int, default=None, metavar="N")
    parser.add_argument("--out", type=Path, default=DATA_PATH, metavar="FILE")
    parser.add_argument("--quiet", action="store_true")
    parser.set_defaults(handler=main)


def default_problems_needing_reference(sizes: tuple[str, ...] = SHIPPED_SIZES) -> list[Problem]:
    """The distinct problems (by content hash) of the default suites at ``sizes`` whose
    optimum is not known by construction, in suite order."""
    seen: set[str] = set()
    chosen = []
    for size in sizes:
        for suite in DEFAULT_SUITES:
            for problem in build_suite(suite, size=size):
                key = problem.content_hash()
                if needs_reference(problem) and key not in seen:
                    seen.add(key)
                    chosen.append(problem)
    return chosen


def solved_entry(problem: Problem) -> dict[str, Any]:
    """The reference record of one problem (a worker's task): the cache's or a new solve."""
    return reference_entry(problem, reference_for(problem, use_shipped=False))


def main(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    problems = default_problems_needing_reference()
    executor = make_executor(workers=args.workers)
    entries = {}
    with progress_bar(len(problems), quiet=args.quiet, description="references") as bar:
        for problem, entry in zip(problems, executor.map(solved_entry, problems), strict=True):
            entries[problem.content_hash()] = entry
            bar.update()
    path = write_reference_data(entries, ReferenceSettings().tag, cpu_model(), args.out)
    elapsed = time.perf_counter() - start
    print(f"{len(entries)} references -> {path} ({path.stat().st_size} bytes, {elapsed:.0f} s)")
    return 0
