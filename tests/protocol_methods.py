"""Methods for the protocol tests (a module, so that worker processes can import them).

Register them with :func:`register`.
"""

from __future__ import annotations

import numpy as np

from ikbench.methods import Method, SpringZeta, register_method
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.problems import Problem, Result, Status
from ikbench.problems.sampling import mid_configuration


class FailsFromMid(Method):
    """Gives up at once from the mid-range configuration (the ``pose`` family's q0); from any
    other start it solves like spring_zeta: a method that only a restart can help."""

    name = "test_fails_from_mid"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        if np.allclose(problem.q0, mid_configuration(problem.robot)):
            return Result(q=np.array(problem.q0, dtype=float), status=Status.MAX_ITER, iterations=1)
        return SpringZeta().solve(problem)


class NeverSolves(Method):
    """Returns its start unchanged, whatever it is."""

    name = "test_never_solves"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        return Result(q=np.array(problem.q0, dtype=float), status=Status.MAX_ITER, iterations=1)


class FixedBaseOnly(NeverSolves):
    """Declares that it takes no floating base (and would fail the test if it were run)."""

    name = "test_fixed_base_only"
    capabilities = Capabilities(floating_base=False)

    def solve(self, problem: Problem) -> Result:
        raise AssertionError("a method was run on a problem outside its capabilities")


def register() -> None:
    """Register every method of this module (idempotent)."""
    for cls in (FailsFromMid, NeverSolves, FixedBaseOnly):
        register_method(cls, origin="tests/protocol_methods.py")
