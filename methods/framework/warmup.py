"""Compile the kernels of the compiled methods into the numba cache (run by ``make`` right
after installing, so that the first ``ikbench run`` or ``make test`` loads them instead of
compiling; ``make`` calls :func:`warm_up`), and load them once per process before any timed
solve (:func:`ensure_warm`, called by
:meth:`ikbench.methods.framework.compiled.CompiledMethod.prepare` and the solve workers).

The compiled methods are those whose :class:`~ikbench.methods.framework.interface.MethodInfo`
says ``compiled=True``, in the order of :func:`compiled_method_names`."""

from __future__ import annotations

import math
import time

from ikbench.methods.framework.interface import method_info
from ikbench.problems import Problem

_WARM = False


def compiled_method_names() -> tuple[str, ...]:
    """The registered methods that declare compiled kernels, tightest speed goal first
    (registration order among equal goals; a method without a goal last)."""
    from ikbench.methods.framework.registry import registered_methods

    compiled = [(n, method_info(c)) for n, c in registered_methods().items()]
    compiled = [(n, info) for n, info in compiled if info.compiled]
    compiled.sort(key=lambda item: math.inf if item[1].speed_goal is None else item[1].speed_goal)
    return tuple(name for name, _ in compiled)


def warm_up(problem: Problem | None = None) -> float:
    """Solve ``problem`` (default: paper Test 1) once with each compiled method, and judge
    each result with the common evaluator (whose kernel every solve's verdict runs); the
    seconds it took."""
    from ikbench.methods.framework.registry import parse_method_spec
    from ikbench.problems import evaluate, paper_problems

    start = time.perf_counter()
    problem = problem or paper_problems()[0]
    for name in compiled_method_names():
        evaluate(problem, parse_method_spec(name).create().solve(problem).q)  # its kernel too
    return time.perf_counter() - start


def ensure_warm() -> None:
    """:func:`warm_up` once per process."""
    global _WARM
    if not _WARM:
        _WARM = True
        warm_up()


if __name__ == "__main__":
    print(f"ikbench: compiled kernels ready in {warm_up():.1f} s")
