"""Methods that log their set-up, for the tests of prepared solvers in the harness.

A module (not test-local classes) so that worker processes can import the classes by
reference. Each writes one line per event to the file named by its ``log`` parameter
(``event pid robot``), which survives the worker processes. Register them with
:func:`register`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ikbench.methods import Method, Parameter, register_method
from ikbench.methods.framework.prepared import PREPARED
from ikbench.problems import Problem, Result, Status


def log_event(log: str, event: str, problem: Problem) -> None:
    """Append ``event pid robot`` to the file ``log`` (nothing when ``log`` is empty)."""
    if log:
        with Path(log).open("a") as file:
            file.write(f"{event} {os.getpid()} {problem.robot.name}\n")


def events(log: Path) -> list[tuple[str, int, str]]:
    """The (event, pid, robot) lines of ``log``, in order."""
    if not log.exists():
        return []
    lines = [line.split() for line in log.read_text().splitlines()]
    return [(event, int(pid), robot) for event, pid, robot in lines]


def _unchanged(problem: Problem) -> Result:
    """q0, not converged: a start the harness never accepts, so every restart runs."""
    return Result(q=np.array(problem.q0, dtype=float), status=Status.MAX_ITER, iterations=1)


class _LoggedSolver:
    """The prepared solver of :class:`CountsPrepares`: logs each query."""

    split = PREPARED

    def __init__(self, log: str) -> None:
        self.log = log

    def solve(self, problem: Problem) -> Result:
        log_event(self.log, "query", problem)
        return _unchanged(problem)


class CountsPrepares(Method):
    """Prepared once per structure (``prepare_structure`` logs ``prepare``, then sleeps
    ``sleep`` s, or raises when ``fail``); each query logs ``query``."""

    name = "test_counts_prepares"
    parameters = {
        "log": Parameter("", "file of the events"),
        "sleep": Parameter(0.0, "sleep in prepare_structure, s"),
        "fail": Parameter(False, "prepare_structure raises"),
    }

    def prepare_structure(self, problem: Problem) -> _LoggedSolver:
        log_event(self.params["log"], "prepare", problem)
        if self.params["fail"]:
            raise RuntimeError("no structure today")
        time.sleep(self.params["sleep"])
        return _LoggedSolver(self.params["log"])

    def solve(self, problem: Problem) -> Result:  # the harness never calls it
        raise AssertionError("the harness asks the prepared solver")


class CountsBegins(Method):
    """A per-solve method (no ``prepare_structure``): logs ``begin`` in ``prepare`` and
    ``solve<n>`` in ``solve``, n counting the solves of this instance."""

    name = "test_counts_begins"
    parameters = {"log": Parameter("", "file of the events")}

    def __init__(self, **overrides: object) -> None:
        super().__init__(**overrides)
        self.solves = 0

    def prepare(self, problem: Problem) -> None:
        log_event(self.params["log"], "begin", problem)

    def solve(self, problem: Problem) -> Result:
        self.solves += 1
        log_event(self.params["log"], f"solve{self.solves}", problem)
        return _unchanged(problem)


class _BufferSolver:
    """The prepared solver of :class:`ReusesBuffers`: one q array and one Result, both
    handed back by every query (as a solver writing into its own buffers may)."""

    split = PREPARED

    def __init__(self, problem: Problem) -> None:
        self.q = np.array(problem.q0, dtype=float)
        self.result = Result(q=self.q, status=Status.MAX_ITER, iterations=1)

    def solve(self, problem: Problem) -> Result:
        self.q[:] = problem.q0
        self.q[0] = problem.targets[0].position[0]  # a value of this query's own
        self.result.iterations = 1 + int(1000 * abs(problem.targets[0].position[1]))
        return self.result


class ReusesBuffers(Method):
    """Prepared once; every query returns the same Result holding the same q array, with
    ``q[0]`` the first target's x and ``iterations`` from its y."""

    name = "test_reuses_buffers"
    parameters: dict = {}

    def prepare_structure(self, problem: Problem) -> _BufferSolver:
        return _BufferSolver(problem)

    def solve(self, problem: Problem) -> Result:  # the harness never calls it
        raise AssertionError("the harness asks the prepared solver")


def register() -> None:
    """Register every method of this module (idempotent)."""
    for cls in (CountsPrepares, CountsBegins, ReusesBuffers):
        register_method(cls, origin="tests/prepared_methods.py")
