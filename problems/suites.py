"""Problem suites, found by name: ``ikbench run --suite NAME``."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from ikbench.problems.exceptions import UnknownSuiteError
from ikbench.problems.families import FAMILIES, Family
from ikbench.problems.paper import paper_problems
from ikbench.problems.problem import Problem

SIZES = ("quick", "standard", "full")
DEFAULT_SIZE = "standard"
Builder = Callable[[int | None, int | None, Sequence[str] | None], list[Problem]]


@dataclass(frozen=True)
class Suite:
    """A named generator of problems.

    Attributes:
        name: Suite name.
        build: ``build(count, seed, robots) -> problems``: ``count`` problems per robot (None:
            the size's count), from ``seed``, on ``robots`` (None: all it applies to); a fixed
            suite ignores count and seed.
        description: One line for ``ikbench list``.
        counts: Problems per robot in each run size; None for a fixed suite.
        record_traces: Whether result rows keep each solve's per-iteration energies and its
            initial and final posture (for figures of individual solves).
    """

    name: str
    build: Builder
    description: str
    counts: Mapping[str, int] | None = None
    record_traces: bool = False

    @property
    def generated(self) -> bool:
        """Whether ``--count`` and ``--seed`` apply."""
        return self.counts is not None


def _family_suite(family: Family) -> Suite:
    def build(count: int | None, seed: int | None, robots: Sequence[str] | None) -> list[Problem]:
        chosen = [r for r in robots or family.robots if r in family.robots]
        per_robot = family.counts[DEFAULT_SIZE] if count is None else count
        return family.generate(per_robot * len(chosen), seed, chosen)

    description = f"{family.description} ({', '.join(family.robots)})"
    return Suite(family.name, build, description, family.counts)


def _paper(count: int | None, seed: int | None, robots: Sequence[str] | None) -> list[Problem]:
    return [p for p in paper_problems() if robots is None or p.robot.name in robots]


SUITES: dict[str, Suite] = {
    "paper": Suite(
        "paper",
        _paper,
        "Section 6 of the paper: Tests 1-4 and the singular test on paper9 (mm)",
        record_traces=True,
    ),
    **{name: _family_suite(family) for name, family in FAMILIES.items()},
}

DEFAULT_SUITES: tuple[str, ...] = tuple(SUITES)


def get_suite(name: str) -> Suite:
    """The suite called ``name``."""
    try:
        return SUITES[name]
    except KeyError:
        raise UnknownSuiteError(
            f"unknown suite {name!r}; available: {', '.join(sorted(SUITES))}"
        ) from None


def build_suite(
    name: str,
    count: int | None = None,
    seed: int | None = None,
    robots: Sequence[str] | None = None,
    size: str = DEFAULT_SIZE,
) -> list[Problem]:
    """Problems of suite ``name``: ``count`` per robot (default: the ``size``'s count) from
    ``seed``, on ``robots``; the same arguments give identical problems."""
    suite = get_suite(name)
    if count is None and suite.counts is not None:
        count = suite.counts[size]
    return suite.build(count, seed, robots)
