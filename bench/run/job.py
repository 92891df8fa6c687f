"""A job: one problem solved by one method variant, and its identity in a result store."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ikbench.bench.results import method_params
from ikbench.methods import MethodVariant
from ikbench.problems import Problem

SolveKey = tuple[str, str, str, str, str]


def _key(suite: str, problem_hash: str, method: str, params: Mapping[str, Any], seed: Any):
    seed = "" if seed is None or seed == "" else str(seed)
    return suite, problem_hash, method, json.dumps(sorted(params.items())), seed


@dataclass(frozen=True)
class Job:
    """One solve to run.

    Attributes:
        problem: The problem.
        variant: The method variant that solves it.
        suite: Suite the problem came from (a row's ``suite``; default: its family).
        record_traces: Keep the per-iteration energies and the initial and final posture in
            the row.
    """

    problem: Problem
    variant: MethodVariant
    suite: str = ""
    record_traces: bool = False

    @property
    def key(self) -> SolveKey:
        """(suite, problem hash, method, parameters, seed): what identifies the solve."""
        p = self.problem
        return _key(
            self.suite or p.family, p.content_hash(), self.variant.name, self.variant.params, p.seed
        )


def row_key(row: Mapping[str, Any]) -> SolveKey:
    """The :attr:`Job.key` of a stored row."""
    return _key(
        str(row["suite"]),
        str(row["problem_hash"]),
        str(row["method"]),
        method_params(row),
        row.get("seed"),
    )
