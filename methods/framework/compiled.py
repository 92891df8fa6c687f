"""The base class of the methods whose iterations run in compiled (numba) kernels."""

from __future__ import annotations

from ikbench.methods.framework.interface import Method
from ikbench.methods.framework.warmup import ensure_warm
from ikbench.problems import Problem


class CompiledMethod(Method):
    """A method whose iterations run in compiled kernels: :meth:`prepare` loads them (from
    the numba cache; compiles on a cold cache) before the first timed solve of a process,
    instead of inside it (measured: 0.14 s from the cache, 20-26 s cold). A subclass
    declares ``info = MethodInfo(compiled=True, ...)`` so that the warm-up solves it."""

    distributions = ("numba",)

    def prepare(self, problem: Problem) -> None:
        ensure_warm()
