"""The value last kept for one problem structure: a look-up for a run of problems that share
their structure (a group's jobs), without a dictionary's weak reference and hash."""

from __future__ import annotations

import weakref
from typing import Generic, TypeVar

from ikbench.problems.problem import Problem

T = TypeVar("T")


class LastStructure(Generic[T]):
    """One value, kept for the robot object and :attr:`Problem.structure` it was made for.

    The caches keyed by robot (weakly) and structure cost about 1.3 us a look-up (a weak
    reference made, a nested tuple hashed); the jobs of one group ask for the same
    structure one after the other, and comparing it with the last one costs a fifth.
    The robot is held weakly, as those caches hold it.
    """

    def __init__(self) -> None:
        self._last: tuple[weakref.ref, tuple, T] | None = None

    def get(self, problem: Problem) -> T | None:
        """The value kept for ``problem``'s robot object and structure, else None."""
        last = self._last
        if last is not None and last[0]() is problem.robot and last[1] == problem.structure:
            return last[2]
        return None

    def keep(self, problem: Problem, value: T) -> T:
        """Keep ``value`` for ``problem``'s robot object and structure; returns it."""
        self._last = (weakref.ref(problem.robot), problem.structure, value)
        return value
