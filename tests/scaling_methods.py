"""Misbehaving methods for the scaling tests: slow, gated, hung, crashing workers.

A module (not test-local classes) so that worker processes, forked or spawned (Dask), can
import the classes by reference. Register them with :func:`register`.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import time
from pathlib import Path

import numpy as np

from ikbench.bench.run.job import REPEAT_BELOW_S
from ikbench.methods import Method, Parameter, SpringZeta, register_method
from ikbench.problems import Problem, Result, Status


def _unchanged(problem: Problem) -> Result:
    return Result(q=np.array(problem.q0, dtype=float), status=Status.MAX_ITER, iterations=0)


class Slow(Method):
    """Sleeps, then returns q0."""

    name = "test_slow"
    parameters = {"delay": Parameter(0.05, "sleep before returning, s")}

    def solve(self, problem: Problem) -> Result:
        time.sleep(self.params["delay"])
        return _unchanged(problem)


GATE_WAIT_S = 600.0  # a gated solve left waiting gives up after this, so no process lingers


class Gated(Method):
    """Returns q0 at once with a ticket, else once the gate is open: a solve takes (removes)
    one of the files ``ticket*`` in the directory ``gate``, or, when none is left, waits
    until ``gate/open`` exists. A test thus decides how many solves a run finishes before
    the others must wait, whatever the load of the machine. Every solve takes longer than
    :data:`REPEAT_BELOW_S`, so that timing repeats never solve a job twice."""

    name = "test_gated"
    parameters = {"gate": Parameter("", "directory of the tickets and of the file 'open'")}

    def solve(self, problem: Problem) -> Result:
        gate = Path(self.params["gate"])
        time.sleep(2 * REPEAT_BELOW_S)
        if not _take_ticket(gate):
            deadline = time.monotonic() + GATE_WAIT_S
            while not (gate / "open").exists() and time.monotonic() < deadline:
                time.sleep(0.01)
        return _unchanged(problem)


def _take_ticket(gate: Path) -> bool:
    """Remove one ticket from ``gate``; whether there was one (one taker per ticket, also
    between processes)."""
    for ticket in sorted(gate.glob("ticket*")):
        try:
            ticket.unlink()
        except FileNotFoundError:
            continue
        return True
    return False


def make_gate(directory: Path, tickets: int) -> Path:
    """A closed gate in ``directory`` with ``tickets`` tickets (see :class:`Gated`)."""
    directory.mkdir(parents=True, exist_ok=True)
    for number in range(tickets):
        (directory / f"ticket{number:04d}").touch()
    return directory


def open_gate(directory: Path) -> None:
    """Let every waiting and later :class:`Gated` solve through."""
    (directory / "open").touch()


class Hang(Method):
    """Never returns in any reasonable time."""

    name = "test_hang"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        time.sleep(3600)
        return _unchanged(problem)


class Segfault(Method):
    """Kills its own process with SIGSEGV, as a crashing native solver would."""

    name = "test_segfault"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        faulthandler.disable()  # no traceback dump from pytest's handler on the test's stderr
        os.kill(os.getpid(), signal.SIGSEGV)
        time.sleep(10)
        return _unchanged(problem)


class Exit(Method):
    """Leaves the process at once, without cleanup."""

    name = "test_exit"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        os._exit(3)


class KilledOnce(Method):
    """The first solve of each problem is killed from outside (SIGKILL, as an out-of-memory
    kill would); later ones solve like spring_zeta. ``marks`` is a directory for the marks."""

    name = "test_killed_once"
    parameters = {"marks": Parameter("", "directory remembering the first solves")}

    def solve(self, problem: Problem) -> Result:
        mark = Path(self.params["marks"]) / problem.id.replace("/", "_")
        if not mark.exists():
            mark.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return SpringZeta().solve(problem)


class KillsOne(Method):
    """Every solve of the problem ``victim`` (its id) is killed from outside (SIGKILL);
    the others solve like spring_zeta."""

    name = "test_kills_one"
    parameters = {"victim": Parameter("", "id of the problem whose solves are killed")}

    def solve(self, problem: Problem) -> Result:
        if problem.id == self.params["victim"]:
            os.kill(os.getpid(), signal.SIGKILL)
        return SpringZeta().solve(problem)


class FailsOnce(KilledOnce):
    """Raises on the first solve of each problem; later ones solve like spring_zeta."""

    name = "test_fails_once"

    def solve(self, problem: Problem) -> Result:
        mark = Path(self.params["marks"]) / problem.id.replace("/", "_")
        if not mark.exists():
            mark.touch()
            raise RuntimeError("deliberate first failure")
        return SpringZeta().solve(problem)


class MarkedHang(Method):
    """Leaves a mark (a file named after its process id in ``marks``) when a solve begins,
    then never returns: a test can wait for solves to be running."""

    name = "test_marked_hang"
    parameters = {"marks": Parameter("", "directory of the marks")}

    def solve(self, problem: Problem) -> Result:
        (Path(self.params["marks"]) / str(os.getpid())).touch()
        time.sleep(3600)
        return _unchanged(problem)


def register() -> None:
    """Register every method of this module (idempotent)."""
    for cls in (Slow, Gated, Hang, Segfault, Exit, KilledOnce, KillsOne, FailsOnce, MarkedHang):
        register_method(cls, origin="tests/scaling_methods.py")
