"""pytest-benchmark glue: the benchmark sample, one timed solve judged by the harness.

One benchmark is one full solve from ``q0``. The method instance is created in the
``setup`` of :meth:`benchmark.pedantic`, outside the timed region; only ``solve`` is
timed. The last round's outcome is judged with
:func:`ikbench.bench.run.solve.judge_outcome`, the same evaluator and row schema as
``ikbench run``, and the row goes into ``benchmark.extra_info``
so that a saved benchmark JSON carries convergence next to time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import Solve, judge_outcome, refused_solve
from ikbench.methods import MethodVariant, method_info, parse_method_spec, registered_methods
from ikbench.problems import SUITES, Problem, build_suite, paper_problems

BENCHMARK_SEED = 6  # fixed: the same sample on every run and machine
PAPER_SUITE = "paper"
EXTRA_INFO_KEYS = ("problem_id", "family", "robot", "method", "status", "verified", "iterations")


def speed_goals() -> dict[str, float]:
    """Each registered method's goal for its time per iteration, as a multiple of the
    Pinocchio floor (its declared ``MethodInfo.speed_goal``; methods without one left out)."""
    goals = {name: method_info(cls).speed_goal for name, cls in registered_methods().items()}
    return {name: goal for name, goal in goals.items() if goal is not None}


def paper_tests() -> list[Problem]:
    """Tests 1-4 of the paper (the singular test is the per-iteration benchmark's problem)."""
    return [p for p in paper_problems() if "singular" not in p.tags]


def suite_sample(name: str, per_group: int, seed: int = BENCHMARK_SEED) -> list[Problem]:
    """``per_group`` problems of suite ``name`` per robot (fixed seed); a fixed suite whole."""
    return build_suite(name, per_group, seed)


class BenchmarkCase(NamedTuple):
    """One benchmarked problem of a suite, or the exception its suite raised when built."""

    suite: str
    problem: Problem | Exception

    @property
    def id(self) -> str:
        """The problem id, or ``SUITE/build-error``."""
        if isinstance(self.problem, Problem):
            return self.problem.id
        return f"{self.suite}/build-error"

    def __repr__(self) -> str:  # pytest-benchmark shows and saves params by repr
        return self.id


def benchmark_problems(per_group: int, seed: int = BENCHMARK_SEED) -> list[BenchmarkCase]:
    """The four paper tests, then a sample of every other suite.

    A suite that fails to build gives one case holding the exception instead of problems,
    so that one broken generator fails its own benchmarks, not the collection of all.
    """
    cases = [BenchmarkCase(PAPER_SUITE, p) for p in paper_tests()]
    seen = {case.id for case in cases}
    for name in SUITES:
        if name == PAPER_SUITE:
            continue
        try:
            sample = suite_sample(name, per_group, seed)
        except Exception as exc:
            cases.append(BenchmarkCase(name, exc))
            continue
        cases += [BenchmarkCase(name, p) for p in sample if p.id not in seen]
        seen.update(p.id for p in sample)
    return cases


def benchmark_variants() -> list[MethodVariant]:
    """Every registered method (built-ins and loaded plugins) with its default parameters."""
    return [parse_method_spec(name) for name in registered_methods()]


def timed_solve(
    benchmark: Any,
    problem: Problem,
    variant: MethodVariant,
    suite: str = "",
    *,
    rounds: int = 5,
    warmup_rounds: int = 1,
) -> Solve:
    """Benchmark ``variant.create().solve(problem)`` and judge the last round.

    Args:
        benchmark: The pytest-benchmark fixture (disabled: one call, no rounds).
        problem: Problem solved from its ``q0`` in every round.
        variant: Method variant; a fresh instance per round, built outside the timing.
        suite: Suite name for the row.
        rounds: Timed rounds when benchmarking is enabled.
        warmup_rounds: Untimed rounds before them.

    Returns:
        The judged Solve of the last round; an exception raised by the constructor or by
        ``solve`` becomes an ``error`` row, as in ``ikbench run``. A problem outside the
        method's capabilities is not timed: its ``not_applicable`` Solve is returned.
    """
    job = Job(problem, variant, suite)
    refused = refused_solve(job)
    if refused is not None:  # outside the method's capabilities: nothing to time
        benchmark.extra_info["not_applicable"] = True
        return refused
    last: list[tuple[Any, float]] = []

    def setup() -> tuple[tuple[Any], dict[str, Any]]:
        try:
            method = variant.create()
            prepare = getattr(method, "prepare", None)
            if callable(prepare):  # robot-only work, untimed as in ikbench run
                prepare(problem)
            return (method,), {}
        except Exception as exc:
            return (exc,), {}

    def target(method: Any) -> None:
        if isinstance(method, Exception):
            last[:] = [(method, 0.0)]
            return
        start = time.perf_counter()
        try:
            outcome = method.solve(problem)
        except Exception as exc:
            outcome = exc
        last[:] = [(outcome, time.perf_counter() - start)]

    benchmark.pedantic(
        target, setup=setup, rounds=rounds, warmup_rounds=warmup_rounds, iterations=1
    )
    outcome, wall = last[0]
    return judge_outcome(job, outcome, wall)


def json_safe(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into plain Python (for the JSON)."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def solve_extra_info(solve: Solve, kind: str = "solve") -> dict[str, Any]:
    """What a benchmark records: a summary (status, iterations, level errors) and the row."""
    row = json_safe(solve.row)
    info: dict[str, Any] = {"kind": kind, "suite": row.get("suite", "")}
    info.update({key: row.get(key) for key in EXTRA_INFO_KEYS})
    info["message"] = row.get("message", "")
    info["level_errors"] = [
        {
            "level": level,
            "energy": row.get(f"energy_l{level}", math.nan),
            "pos_err_mm": row.get(f"pos_err_mm_l{level}", math.nan),
            "rot_err_deg": row.get(f"rot_err_deg_l{level}", math.nan),
        }
        for level in range(int(row.get("n_levels", 0)))
    ]
    info["row"] = row
    return info
