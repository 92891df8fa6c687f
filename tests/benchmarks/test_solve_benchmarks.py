"""One benchmark per (method, problem): a full solve from q0, judged by the harness.

Parametrized over every method registered at start-up (built-ins and plugins) and over
the four paper tests plus a fixed seeded sample of every suite, per family and robot;
grouped by family. ``extra_info`` carries the harness row (status, verified success,
iterations, final level errors), so a saved JSON holds convergence next to time.
"""

from __future__ import annotations

import json

import pytest

from ikbench.bench.measure.benchmarks import solve_extra_info, timed_solve
from ikbench.problems import Problem, Status

# Every method on every suite's sample: the slow tier, even as a smoke test.
pytestmark = pytest.mark.slow


def test_solve(benchmark, ikbench_case, ikbench_variant, ikbench_timing, ikbench_rounds) -> None:
    suite, problem = ikbench_case
    if not isinstance(problem, Problem):
        pytest.fail(f"suite {suite!r} could not be built: {type(problem).__name__}: {problem}")
    benchmark.group = problem.family
    solve = timed_solve(
        benchmark,
        problem,
        ikbench_variant,
        suite,
        rounds=ikbench_rounds if ikbench_timing else 1,
        warmup_rounds=1 if ikbench_timing else 0,
    )
    info = solve_extra_info(solve)
    benchmark.extra_info.update(info)
    json.dumps(info)  # must serialise into --benchmark-json / --benchmark-autosave
    row = solve.row
    if row["status"] == Status.NOT_APPLICABLE:
        pytest.skip(row["message"])
    assert row["status"] != Status.ERROR, row["message"]
    assert row["status"] in set(Status)
    assert row["verified"] == (row["status"] == Status.CONVERGED)
    assert 0 <= row["iterations"] <= problem.max_iter
    assert info["level_errors"] and len(info["level_errors"]) == problem.n_levels
