"""Harness time per solve of one solver group, warm and cold: where a run's figure comes from.

Run: ``python tools/harness_floor.py [--method spring_zeta] [--other mink] [--robot panda]
[--groups 12]``. One process; the groups are ``pose`` problems of one robot, each of
:data:`~ikbench.bench.run.solve.GROUP_JOBS` jobs, solved and judged by
:func:`~ikbench.bench.run.solve.solve_group` and their store lines encoded, as the serial
executor does. The harness per solve is the group's elapsed time less its methods' own
(``wall_time_s``), per job, under five conditions:

- ``warm``: the same group again and again (the floor of this design: code and data hot);
- ``other method between``: the same group, with a group of ``--other`` solved before each
  (its code and data through the caches, as a run's other methods are);
- ``new problems``: another group of new problems each time (their objects never touched
  before, their per-problem columns made then: what a run's first method pays);
- ``new problems, other method between``: both, as in a run's first method;
- ``problems judged by other before``: problems whose per-problem columns another method's
  rows made earlier in the process (their objects touched then, and since pushed out of the
  caches by the other conditions' work), as for a run's later methods on a problem.

The first two groups of each condition are left out (their one-time set-up); the median
and the range of the others are printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable

from ikbench.bench.run.executors import solver_runs
from ikbench.bench.run.job import Attempts, Job, grouped_order
from ikbench.bench.run.pipeline import plan
from ikbench.bench.run.plan import Selection
from ikbench.bench.run.rows import warm_rows
from ikbench.bench.run.solve import GROUP_JOBS, solve_group
from ikbench.bench.run.store import encode_row
from ikbench.methods.framework.warmup import ensure_warm
from ikbench.problems.exceptions import IkBenchError

SKIPPED = 2  # groups left out at the start of each condition (one-time set-up)


def groups_of(method: str, robot: str, groups: int) -> list[list[Job]]:
    """``groups`` solver groups of ``method`` on new ``pose`` problems of ``robot``."""
    selection = Selection(
        suites=["pose"], count=GROUP_JOBS * groups, robots=[robot], methods=[method]
    )
    jobs = plan(selection, Attempts(repeat=1))
    return [[jobs[i] for i in run] for run in solver_runs(jobs, grouped_order(jobs))]


def harness_per_solve(group: list[Job]) -> float:
    """The harness seconds per job of one group: solved, judged and encoded, less the
    methods' own time."""
    begun = time.perf_counter()
    solved = solve_group(group)
    for solve, _ in solved:
        solve.encoded = encode_row(solve.row)
    elapsed = time.perf_counter() - begun
    method = sum(float(solve.row["wall_time_s"]) for solve, _ in solved)
    return (elapsed - method) / len(solved)


def condition(
    groups: list[list[Job]], before: Callable[[], object] | None, same: bool
) -> list[float]:
    """The harness per solve (s) of each group after the first :data:`SKIPPED`."""
    figures = []
    for group in groups:
        if before is not None:
            before()
        figures.append(harness_per_solve(groups[0] if same else group))
    return figures[SKIPPED:]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="spring_zeta")
    parser.add_argument("--other", default="mink")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--groups", type=int, default=12)
    args = parser.parse_args(argv)
    if args.groups < 1:
        parser.error(f"--groups must be >= 1, got {args.groups}")
    try:
        measure(args)
    except IkBenchError as exc:  # an unknown method or robot, a bad parameter: its message
        parser.exit(2, f"{parser.prog}: error: {exc}\n")


def measure(args: argparse.Namespace) -> None:
    """Print the harness per solve under each condition (:func:`main`'s arguments)."""
    ensure_warm()
    count = args.groups + SKIPPED
    mine = groups_of(args.method, args.robot, 3 * count)  # the problems of three conditions
    first, second, third = mine[:count], mine[count : 2 * count], mine[2 * count :]
    other = groups_of(args.other, args.robot, 1)[0]
    warm_rows([job for group in mine for job in group] + other)
    for group in third:  # judged by the other method first, long before they are measured
        solve_group([dataclasses.replace(job, variant=other[0].variant) for job in group])
    between = lambda: solve_group(other)  # noqa: E731
    conditions = {
        "warm": (first, None, True),
        f"{args.other} between": (first, between, True),
        "new problems": (first, None, False),  # its first two, touched already, left out
        f"new problems, {args.other} between": (second, between, False),
        f"problems judged by {args.other} before": (third, None, False),
    }
    print(f"{args.method} on {args.robot} pose, groups of {GROUP_JOBS} jobs, harness per solve:")
    for name, (groups, before, same) in conditions.items():
        us = [1e6 * s for s in condition(groups, before, same)]
        print(
            f"  {name:32s} median {statistics.median(us):6.1f} us "
            f"(range {min(us):.1f}-{max(us):.1f}, {len(us)} group{'s' * (len(us) != 1)})"
        )


if __name__ == "__main__":
    main()
