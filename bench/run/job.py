"""A job: one problem solved by one method variant, and its identity in a result store."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ikbench.bench.results import method_params
from ikbench.methods import MethodVariant
from ikbench.methods.framework.prepared import structure_key
from ikbench.problems import Problem

SolveKey = tuple[str, str, str, str, str, str]
SolverKey = tuple[str, tuple[tuple[str, Any], ...], Hashable, bool]
REPEAT_BELOW_S = 0.01  # timing repeats only for jobs faster than this


@dataclass(frozen=True)
class Attempts:
    """How a job is solved: from q0, then (restarts) from seeded random configurations
    within the limits until the common evaluator confirms success, for at most ``budget_s``
    of solve time or ``restarts`` more starts; and the whole job ``repeat`` times for its
    timing when it takes less than :data:`REPEAT_BELOW_S`.

    Attributes:
        budget_s: Solve-time budget, s; None: no budget (a budget is checked between
            starts: a start that is running when it is spent may finish later).
        restarts: Starts after the first (a count, for rows that do not depend on timing);
            with a budget, the most allowed (unbounded if 0).
        repeat: Timing runs of the whole job.
    """

    budget_s: float | None = None
    restarts: int = 0
    repeat: int = 1

    @property
    def restarting(self) -> bool:
        """Whether more than one start is allowed."""
        return self.budget_s is not None or self.restarts > 0

    @property
    def tag(self) -> str:
        """What changes the rows (part of a job's key): the budget and the restart count."""
        if not self.restarting:
            return ""
        budget = "" if self.budget_s is None else f"{self.budget_s * 1e3:g}ms"
        return f"{budget}/{self.restarts}"


def _key(
    suite: str, problem_hash: str, method: str, params: Mapping[str, Any], seed: Any, tag: str
):
    seed = "" if seed is None or seed == "" else str(seed)
    return suite, problem_hash, method, json.dumps(sorted(params.items())), seed, tag


@dataclass(frozen=True, eq=False)
class Job:
    """One solve to run.

    Attributes:
        problem: The problem.
        variant: The method variant that solves it.
        suite: Suite the problem came from (a row's ``suite``; default: its family).
        record_traces: Keep the per-iteration energies and the initial and final posture in
            the row.
        attempts: Restarts, budget and timing repeats.
        start: The configuration this attempt starts from (None: the problem's q0).
    """

    problem: Problem
    variant: MethodVariant
    suite: str = ""
    record_traces: bool = False
    attempts: Attempts = Attempts()
    start: np.ndarray | None = None

    @property
    def key(self) -> SolveKey:
        """(suite, problem hash, method, parameters, seed, attempts): what identifies it."""
        p = self.problem
        return _key(
            self.suite or p.family,
            p.content_hash(),
            self.variant.name,
            self.variant.params,
            p.seed,
            self.attempts.tag,
        )

    @property
    def problem_for_start(self) -> Problem:
        """The problem the method is given: the problem, from :attr:`start` if set (one
        object per job: the caches keyed by problem object see one problem)."""
        return self.problem if self.start is None else self._problem_from_start

    @cached_property
    def _problem_from_start(self) -> Problem:
        assert self.start is not None, "asked only for a job with a start"
        return dataclasses.replace(self.problem, q0=self.start)

    def starting_at(self, start: np.ndarray) -> Job:
        """This job from another start."""
        return dataclasses.replace(self, start=start)


def _attempts_tag(row: Mapping[str, Any]) -> str:
    budget_ms, restarts = row.get("budget_ms"), row.get("max_restarts") or 0
    budget_s = None if budget_ms is None or math.isnan(float(budget_ms)) else budget_ms / 1e3
    return Attempts(budget_s, int(restarts)).tag


def row_key(row: Mapping[str, Any]) -> SolveKey:
    """The :attr:`Job.key` of a stored row."""
    return _key(
        str(row["suite"]),
        str(row["problem_hash"]),
        str(row["method"]),
        method_params(row),
        row.get("seed"),
        _attempts_tag(row),
    )


def solver_key(job: Job) -> SolverKey:
    """Which prepared solver answers ``job``: its method, every parameter value, and the
    :func:`~ikbench.methods.framework.prepared.structure_key` of its problem (the start
    does not matter), and whether the suite keeps traces."""
    variant = job.variant
    return variant.name, variant.params_key, structure_key(job.problem), job.record_traces


def grouped_order(jobs: Sequence[Job]) -> list[int]:
    """The job indices grouped by :func:`solver_key`: the groups in the order of their
    first job, each group's jobs in job order (a stable sort), so that a worker given a run
    of them prepares each method variant and structure once."""
    first: dict[SolverKey, int] = {}
    keys = [first.setdefault(solver_key(job), len(first)) for job in jobs]
    return sorted(range(len(jobs)), key=keys.__getitem__)
