"""Problem suites, found by name: ``ikbench run --suite NAME``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ikbench.problems.exceptions import UnknownSuiteError
from ikbench.problems.families import FAMILIES, Family
from ikbench.problems.paper import paper_problems
from ikbench.problems.problem import Problem


@dataclass(frozen=True)
class Suite:
    """A named generator of problems.

    Attributes:
        name: Suite name.
        build: ``build(count, seed) -> problems``; fixed suites ignore both arguments.
        description: One line for ``ikbench list``.
        default_count: Problems generated when ``--count`` is not given.
        record_traces: Whether result rows keep each solve's per-iteration energies and its
            initial and final posture (for figures of individual solves).
    """

    name: str
    build: Callable[[int | None, int | None], list[Problem]]
    description: str
    default_count: int | None = None
    record_traces: bool = False


PROBLEMS_PER_ROBOT = 4  # default sample: keeps ``ikbench run`` well under 5 minutes on 2 cores


def _family_suite(family: Family) -> Suite:
    default_count = PROBLEMS_PER_ROBOT * len(family.robots)

    def build(count: int | None, seed: int | None) -> list[Problem]:
        return family.generate(default_count if count is None else count, seed)

    description = f"{family.description} ({', '.join(family.robots)})"
    return Suite(family.name, build, description, default_count)


SUITES: dict[str, Suite] = {
    "paper": Suite(
        "paper",
        lambda count, seed: paper_problems(),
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


def build_suite(name: str, count: int | None = None, seed: int | None = None) -> list[Problem]:
    """Problems of suite ``name``; the same (count, seed) gives identical problems."""
    return get_suite(name).build(count, seed)
