"""Compile the kernels of the built-in compiled methods into the numba cache (run by
``make`` right after installing, so that the first ``ikbench run`` or ``make test`` loads
them instead of compiling; ``python -m ikbench.methods.framework.warmup``)."""

from __future__ import annotations

import time

from ikbench.methods.framework.registry import parse_method_spec
from ikbench.problems import paper_problems

COMPILED_METHODS = ("spring_zeta", "spring", "multiplier", "dls_nullspace")


def warm_up() -> float:
    """Solve paper Test 1 once with each compiled method; the seconds it took."""
    start = time.perf_counter()
    problem = paper_problems()[0]
    for name in COMPILED_METHODS:
        parse_method_spec(name).create().solve(problem)
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"ikbench: compiled kernels ready in {warm_up():.1f} s")
