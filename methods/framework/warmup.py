"""Compile the kernels of the built-in compiled methods into the numba cache (run by
``make`` right after installing, so that the first ``ikbench run`` or ``make test`` loads
them instead of compiling; ``make`` calls :func:`warm_up`), and load them
once per process before any timed solve (:class:`CompiledMethod`)."""

from __future__ import annotations

import time

from ikbench.methods.framework.protocol import Method
from ikbench.problems import Problem

COMPILED_METHODS = ("spring_zeta", "spring", "multiplier", "dls_nullspace")
_WARM = False


def warm_up() -> float:
    """Solve paper Test 1 once with each compiled method; the seconds it took."""
    from ikbench.methods.framework.registry import parse_method_spec
    from ikbench.problems import paper_problems

    start = time.perf_counter()
    problem = paper_problems()[0]
    for name in COMPILED_METHODS:
        parse_method_spec(name).create().solve(problem)
    return time.perf_counter() - start


def ensure_warm() -> None:
    """:func:`warm_up` once per process."""
    global _WARM
    if not _WARM:
        _WARM = True
        warm_up()


class CompiledMethod(Method):
    """A method whose iterations run in compiled kernels: :meth:`prepare` loads them (from
    the numba cache; compiles on a cold cache) before the first timed solve of a process,
    instead of inside it (measured: 0.14 s from the cache, 20-26 s cold)."""

    distributions = ("numba",)

    def prepare(self, problem: Problem) -> None:
        ensure_warm()


if __name__ == "__main__":
    print(f"ikbench: compiled kernels ready in {warm_up():.1f} s")
