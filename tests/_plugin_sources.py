"""Source text of small plugin modules for the plugin tests, and a registry sandbox."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from ikbench.methods.framework import registry

# The method interface only, no base class: a good method, and one per kind of bad answer.
MISBEHAVING = textwrap.dedent(
    """
    import numpy as np

    from ikbench.methods import iterate
    from ikbench.problems import Result, Status


    class Fine:
        name = "plugin_fine"
        parameters = {"gain": 1.0}

        def __init__(self, gain=1.0):
            self.gain = gain

        def solve(self, problem):
            from ikbench.methods.spring_zeta import SpringZeta

            return SpringZeta().solve(problem)


    class Raises:
        name = "plugin_raises"
        parameters = {}

        def solve(self, problem):
            raise RuntimeError("deliberate failure in plugin solve")


    class WrongSize:
        name = "plugin_wrong_size"
        parameters = {}

        def solve(self, problem):
            return Result(q=np.zeros(problem.robot.nq + 2), status=Status.CONVERGED, iterations=1)


    class NotFinite:
        name = "plugin_not_finite"
        parameters = {}

        def solve(self, problem):
            q = np.full(problem.robot.nq, np.inf)
            return Result(q=q, status=Status.CONVERGED, iterations=3)


    class NotAResult:
        name = "plugin_not_a_result"
        parameters = {}

        def solve(self, problem):
            return problem.q0
    """
)

# Counts its solves in the file named by the environment variable COUNT_FILE.
COUNTING = textwrap.dedent(
    """
    import os

    from ikbench.methods.spring_zeta import SpringZeta


    class Counting:
        name = "plugin_counting"
        parameters = {}

        def solve(self, problem):
            with open(os.environ["COUNT_FILE"], "a") as f:
                f.write(problem.id + "\\n")
            return SpringZeta().solve(problem)


    IKBENCH_METHODS = [Counting]
    """
)


def write_plugin(directory: Path, name: str, source: str) -> Path:
    """Write ``source`` to ``directory/name.py`` and return the path."""
    path = directory / f"{name}.py"
    path.write_text(source)
    return path


@pytest.fixture
def sandbox_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Methods registered during the test are forgotten afterwards."""
    monkeypatch.setattr(registry, "_registry", dict(registry._registry))
    monkeypatch.setattr(registry, "_origins", dict(registry._origins))
    monkeypatch.delenv("IKBENCH_PLUGINS", raising=False)
