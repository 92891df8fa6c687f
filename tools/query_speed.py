"""Time per query of the compiled methods prepared once, against today's solve(problem).

Run: ``python tools/query_speed.py [count]``. On ``count`` Panda ``pose`` problems (q0 mid
range): the median time per query of a solver prepared once and of ``method.solve(problem)``
(which prepares per call), the fixed cost per query (least-squares intercept of query time
against iterations, us) and the time per iteration against the floor (one Pinocchio pass
and the stack's e and J, ``TaskStack.update``). Each query is timed as the best of 5.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

from ikbench.methods import parse_method_spec
from ikbench.methods.framework.prepared import prepare_solver
from ikbench.problems import TaskStack, build_suite


def best_of(call, repeat: int = 5) -> float:
    """The least wall time of ``repeat`` calls, s."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def main(count: int) -> None:
    problems = build_suite("pose", count=count, robots=["panda"])
    stack = TaskStack(problems[0])
    floor = np.median([best_of(lambda p=p: stack.update(p.q0), 20) for p in problems[:50]])
    print(f"{count} Panda pose queries; floor {floor * 1e6:.2f} us per iteration")
    for spec in ("spring_zeta", "multiplier", "dls_nullspace"):
        method = parse_method_spec(spec).create()
        solver = prepare_solver(method, problems[0])
        solver.traces = False
        iterations = np.array([solver.solve(p).iterations for p in problems])
        query = np.array([best_of(lambda p=p, s=solver: s.solve(p)) for p in problems])
        whole = np.array([best_of(lambda p=p, m=method: m.solve(p)) for p in problems])
        slope, intercept = np.polyfit(iterations, query, 1)
        capped = [dataclasses.replace(p, max_iter=0) for p in problems]
        zero = np.median([best_of(lambda p=p, s=solver: s.solve(p)) for p in capped]) - floor
        print(
            f"{spec:14s} median query {np.median(query) * 1e6:6.1f} us "
            f"(solve(problem) {np.median(whole) * 1e6:6.1f} us), "
            f"median {np.median(iterations):.0f} iterations; fixed {intercept * 1e6:5.1f} us "
            f"(intercept), {zero * 1e6:4.1f} us (0-update query less the floor), "
            f"per iteration {slope * 1e6:5.2f} us "
            f"= {slope / floor:.2f} x floor"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
