"""Problem suites, found by name: ``ikbench run --suite NAME``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from problems.exceptions import UnknownSuiteError
from problems.generators import FAMILY_SPECS, generate
from problems.layouts import SHIPPED_ROBOTS
from problems.paper import paper_problems
from problems.problem import Problem


@dataclass(frozen=True)
class Suite:
    """A named generator of problems.

    Attributes:
        name: Suite name.
        build: ``build(count, seed) -> problems``; fixed suites ignore both arguments.
        description: One line for ``ikbench list``.
        default_count: Problems generated when ``--count`` is not given.
    """

    name: str
    build: Callable[[int | None, int | None], list[Problem]]
    description: str
    default_count: int | None = None


# Default sample of every generated family: four problems per shipped robot, so that
# ``ikbench run`` with no arguments stays well under 5 minutes on 2 cores (docs/problems.md).
FAMILY_DEFAULT_COUNT = 4 * len(SHIPPED_ROBOTS)


def _family_suite(family: str) -> Suite:
    def build(count: int | None, seed: int | None) -> list[Problem]:
        return generate(family, FAMILY_DEFAULT_COUNT if count is None else count, seed)

    spec = FAMILY_SPECS[family]
    return Suite(
        family, build, f"{spec.description} ({', '.join(SHIPPED_ROBOTS)})", FAMILY_DEFAULT_COUNT
    )


SUITES: dict[str, Suite] = {
    "paper": Suite(
        "paper",
        lambda count, seed: paper_problems(),
        "Section 6 of the paper: Tests 1-4 and the singular test on paper9 (mm)",
    ),
    **{family: _family_suite(family) for family in FAMILY_SPECS},
}

DEFAULT_SUITES: tuple[str, ...] = ("paper", *FAMILY_SPECS)


def build_suite(name: str, count: int | None = None, seed: int | None = None) -> list[Problem]:
    """Problems of suite ``name``; the same (count, seed) gives identical problems."""
    try:
        suite = SUITES[name]
    except KeyError:
        raise UnknownSuiteError(
            f"unknown suite {name!r}; available: {', '.join(sorted(SUITES))}"
        ) from None
    return suite.build(count, seed)
