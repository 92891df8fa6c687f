"""What a run solves: problems from suites and problem files, their references, and the
method variants each suite runs by default."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from ikbench.bench.run.job import Job
from ikbench.methods import MethodVariant, parse_method_spec
from ikbench.problems import DEFAULT_SUITES, Problem, get_suite, load_problems, with_reference
from ikbench.problems.exceptions import IkBenchError
from ikbench.problems.reference import needs_reference


class PlanError(IkBenchError, ValueError):
    """The run's selection cannot be planned (a bad count, a repeated file or job)."""


MULTIPLIER_ALPHAS = tuple(round(0.1 * k, 1) for k in range(2, 13))  # 0.2, 0.3, ..., 1.2
BASELINE_METHODS: tuple[str, ...] = ("dls_nullspace", "mink", "hqp")
PAPER_METHODS: tuple[str, ...] = (
    "spring",
    "spring_zeta",
    *(f"multiplier:alpha={alpha}" for alpha in MULTIPLIER_ALPHAS),
    *BASELINE_METHODS,
)
# Methods run on every suite unless ``--method`` is given.
GENERAL_METHODS: tuple[str, ...] = ("spring_zeta", "multiplier", *BASELINE_METHODS)
SUITE_METHODS: dict[str, tuple[str, ...]] = {"paper": PAPER_METHODS}


class SuiteProblem(NamedTuple):
    """A problem, the suite it came from, and whether its rows keep traces."""

    suite: str
    problem: Problem
    record_traces: bool = False


def default_method_specs(suite: str) -> tuple[str, ...]:
    """Method specs run on ``suite`` when the user names none."""
    return SUITE_METHODS.get(suite, GENERAL_METHODS)


def suite_problems(
    suites: Sequence[str], count: int | None = None, seed: int | None = None
) -> list[SuiteProblem]:
    """The problems of each named suite (the same count and seed give the same problems)."""
    planned = []
    for name in suites:
        suite = get_suite(name)
        planned += [SuiteProblem(name, p, suite.record_traces) for p in suite.build(count, seed)]
    return planned


def check_selection(
    suites: Sequence[str] | None,
    files: Sequence[Path],
    count: int | None,
    seed: int | None,
    method_specs: Sequence[str] | None,
) -> None:
    """Refuse, before any work, unknown suites and methods, a count below 1, a count or seed
    that no selected suite uses, and a problem file given twice."""
    for spec in method_specs or ():
        parse_method_spec(spec)
    if count is not None and count < 1:
        raise PlanError(f"--count must be a positive number of problems, got {count}")
    names = list(suites) if suites else ([] if files else list(DEFAULT_SUITES))
    generated = [name for name in names if get_suite(name).default_count is not None]
    if (count is not None or seed is not None) and not generated:
        fixed = ", ".join(repr(n) for n in names) or "problem files"
        verb = "is" if len(names) == 1 else "are"
        raise PlanError(f"--count and --seed apply to generated suites; {fixed} {verb} fixed")
    resolved = [Path(f).resolve() for f in files]
    twice = sorted({str(p) for p in resolved if resolved.count(p) > 1})
    if twice:
        raise PlanError(f"problem file given twice: {', '.join(twice)}")


def file_problems(paths: Sequence[Path]) -> list[SuiteProblem]:
    """The problems of each problem file, suite ``file:NAME`` (``file:PATH`` where two files
    share a name); every file is validated before any problem is returned."""
    loaded = [(Path(path), load_problems(path)) for path in paths]
    names = [path.name for path, _ in loaded]
    planned = []
    for path, problems in loaded:
        label = f"file:{path.name if names.count(path.name) == 1 else path}"
        planned += [SuiteProblem(label, p) for p in problems]
    return planned


def planned_problems(
    suites: Sequence[str] | None,
    files: Sequence[Path] = (),
    count: int | None = None,
    seed: int | None = None,
) -> list[SuiteProblem]:
    """File problems, then the suites' (default: every suite when no file is given)."""
    planned = file_problems(files)
    names = list(suites) if suites else ([] if planned else list(DEFAULT_SUITES))
    return planned + suite_problems(names, count, seed)


def missing_references(planned: Sequence[SuiteProblem]) -> int:
    """How many problems still need a reference solution."""
    return sum(needs_reference(p.problem) for p in planned)


def with_references(planned: Sequence[SuiteProblem]) -> list[SuiteProblem]:
    """Problems with their cached or freshly computed reference energies."""
    return [p._replace(problem=with_reference(p.problem)) for p in planned]


def plan_jobs(planned: Sequence[SuiteProblem], method_specs: Sequence[str] | None) -> list[Job]:
    """One job per problem and method variant: ``method_specs``, or each suite's defaults."""
    variants: dict[str, list[MethodVariant]] = {}
    jobs = []
    for suite, problem, record_traces in planned:
        if suite not in variants:
            specs = method_specs or default_method_specs(suite)
            variants[suite] = [parse_method_spec(spec) for spec in specs]
        jobs += [Job(problem, variant, suite, record_traces) for variant in variants[suite]]
    if not jobs:
        raise PlanError("nothing to run: the selection holds no problem")
    seen: set = set()
    for job in jobs:
        if job.key in seen:
            raise PlanError(
                f"the job {job.problem.id!r} (suite {job.suite!r}) x {job.variant.label!r} "
                "appears twice: a problem repeated in a file, or a method given twice"
            )
        seen.add(job.key)
    return jobs
