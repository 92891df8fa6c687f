"""The batched entry point: many queries in one call, on worker processes forked with the
prepared solver, bit-identical to the per-query loop."""

from __future__ import annotations

import numpy as np
import pytest

import ikbench
from ikbench.methods import parse_method_spec
from ikbench.methods.framework.batch import (
    BatchPool,
    chunked,
    pack_results,
    solve_many,
    unpack_results,
)
from ikbench.methods.framework.prepared import prepare_solver
from ikbench.problems import ProblemDefinitionError, Result, Status, build_suite


@pytest.fixture(scope="module")
def pose_problems() -> list:
    return build_suite("pose", count=12, robots=["panda"])


def _assert_same(results: list, expected: list) -> None:
    assert len(results) == len(expected)
    for got, want in zip(results, expected, strict=True):
        np.testing.assert_array_equal(got.q, want.q)
        assert (got.status, got.iterations) == (want.status, want.iterations)
        np.testing.assert_array_equal(got.level_energy_trace, want.level_energy_trace)


def test_chunks_are_contiguous_in_order_and_cover_every_item() -> None:
    items = list(range(11))
    chunks = chunked(items, 4)
    assert [x for chunk in chunks for x in chunk] == items
    assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    assert chunked(items[:2], 8) == [[0], [1]]


@pytest.mark.parametrize("spec", ["spring_zeta", "multiplier", "dls_nullspace"])
def test_solver_solve_many_on_two_workers_equals_the_loop_bit_for_bit(
    spec: str, pose_problems: list
) -> None:
    problem = pose_problems[0]
    frames = [t.frame for t in problem.targets]
    solver = ikbench.prepare(
        spec, "panda", frames=frames, stopping=problem.stopping, max_iter=problem.max_iter
    )
    queries = [([(p.targets[0].position, p.targets[0].rotation)], p.q0) for p in pose_problems]
    loop = [solver.solve(targets, q0) for targets, q0 in queries]
    _assert_same(solver.solve_many(queries, workers=2), loop)
    _assert_same(solver.solve_many(queries, workers=1), loop)
    # and both as the method's own solve(problem)
    method = parse_method_spec(spec).create()
    for result, p in zip(loop, pose_problems, strict=True):
        np.testing.assert_array_equal(result.q, method.solve(p).q)


def test_a_pool_answers_batch_after_batch_of_harness_queries(pose_problems: list) -> None:
    prepared = prepare_solver(parse_method_spec("spring_zeta").create(), pose_problems[0])
    loop = [prepared.solve(p) for p in pose_problems]
    with BatchPool(lambda i: prepared.solve(pose_problems[i]), workers=2) as pool:
        for _ in range(2):
            _assert_same(pool.solve_many(range(len(pose_problems))), loop)


def test_a_worker_error_reaches_the_caller() -> None:
    def solve(query: int):
        raise ValueError(f"bad query {query}")

    with pytest.raises(ValueError, match="bad query"):
        solve_many(solve, [1, 2, 3], workers=2)
    with pytest.raises(ValueError, match="workers"):
        BatchPool(solve, workers=0)


def test_a_bad_query_in_a_solvers_pool_is_named_and_the_pool_goes_on(pose_problems) -> None:
    """Checked before any is solved, as ``solve_many`` checks (a worker raising the error
    had broken the whole pool: the error did not survive pickling)."""
    solver = ikbench.prepare("spring_zeta", "panda", frames=["panda_hand_tcp"], max_iter=100)
    queries = [([(p.targets[0].position, p.targets[0].rotation)], p.q0) for p in pose_problems]
    bad = list(queries)
    bad[5] = ([(np.array([np.nan, 0.0, 0.0]), np.eye(3))], pose_problems[5].q0)
    with solver.pool(workers=2) as pool:
        with pytest.raises(ProblemDefinitionError, match=r"queries\[5\] targets\[0\] position"):
            pool.solve_many(bad)
        _assert_same(pool.solve_many(queries), [solver.solve(*query) for query in queries])


def test_a_problem_error_raised_in_a_worker_reaches_the_caller_whole() -> None:
    def solve(query: int):
        if query == 3:
            raise ProblemDefinitionError("targets[0].frame", f"no frame in query {query}")
        return Result(q=np.zeros(1), status=Status.CONVERGED, iterations=query)

    with BatchPool(solve, workers=2) as pool:
        with pytest.raises(ProblemDefinitionError, match="no frame in query 3") as info:
            pool.solve_many([1, 2, 3, 4])
        assert info.value.field == "targets[0].frame"
        assert [r.iterations for r in pool.solve_many([1, 2])] == [1, 2]  # not broken


def test_a_worker_that_dies_raises_instead_of_hanging() -> None:
    import os
    import signal
    import threading
    from concurrent.futures.process import BrokenProcessPool

    def solve(query: int):
        os.kill(os.getpid(), signal.SIGKILL)  # as an out-of-memory kill would

    outcome: list[BaseException] = []

    def call() -> None:
        try:
            solve_many(solve, [1, 2, 3, 4], workers=2)
        except BaseException as exc:
            outcome.append(exc)

    caller = threading.Thread(target=call, daemon=True)
    caller.start()
    caller.join(timeout=60.0)  # a hang is the defect: fail instead of waiting forever
    assert not caller.is_alive(), "solve_many hung after a worker died"
    assert outcome and isinstance(outcome[0], BrokenProcessPool)


def test_packed_results_unpack_exactly_traces_and_info_included(pose_problems: list) -> None:
    prepared = prepare_solver(parse_method_spec("spring_zeta").create(), pose_problems[0])
    results = [prepared.solve(p) for p in pose_problems[:4]]  # traces on: rows differ
    assert len({r.level_energy_trace.shape for r in results}) > 1
    unpacked = unpack_results(pack_results(results))
    _assert_same(unpacked, results)
    assert [r.info for r in unpacked] == [r.info for r in results]
