"""Many queries in one call, spread over worker processes (:class:`BatchPool`,
:func:`solve_many`).

The kinematics of every iteration is Pinocchio's, called from Python, and neither it nor the
kernels release the GIL, so threads would take turns; the cores are used by processes. A
pool forks its workers from the calling process *after* the solver is prepared: each worker
inherits the prepared solver (its stack, buffers and loaded kernels) and answers a
contiguous chunk of the queries with the very ``solve`` the caller would call in a loop, so
a batch gives the same results, bit for bit, as the loop (one code path). Only the queries
and the results cross the process boundary, one message per chunk; a chunk's results
travel packed (:func:`pack_results`: their q stacked into one array, their traces into
another), since pickling a :class:`Result` each costs tens of microseconds, as much as a
query.

A worker that dies raises ``concurrent.futures.process.BrokenProcessPool`` in the caller.
Results equal the loop's for a ``solve`` that keeps no state from one query to the next
(each worker starts from the state at fork time), as the prepared solvers do.

Forking costs a few milliseconds per worker: a :class:`BatchPool` kept open answers batch
after batch; :func:`solve_many` opens one for a single call. ``workers=1`` is the loop in
the calling process.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from ikbench.problems import Result, Status

QuerySolve = Callable[[Any], Result]
CHUNKS_PER_WORKER = 4  # enough to even out chunks of unequal iterations, few messages

_INHERITED: dict[int, QuerySolve] = {}  # the pools' solve functions, inherited by fork


def pack_results(results: Sequence[Result]) -> tuple:
    """``results`` as a few arrays and lists, cheap to pickle (:func:`unpack_results`
    rebuilds them exactly); results whose q or traces differ in shape stay as they are."""
    qs = [r.q for r in results]
    traces = [r.level_energy_trace for r in results]
    if len({q.shape for q in qs}) > 1 or len({t.shape[1:] for t in traces}) > 1:
        return ("results", list(results))
    rows = [t.shape[0] for t in traces]
    return (
        "packed",
        np.stack(qs),
        [r.status.value for r in results],
        [r.iterations for r in results],
        np.concatenate(traces) if traces else np.zeros((0, 0)),
        rows,
        [(r.message, r.info, r.wall_time_s, r.evaluation) for r in results],
    )


def unpack_results(packed: tuple) -> list[Result]:
    """The results :func:`pack_results` packed."""
    if packed[0] == "results":
        return list(packed[1])
    _, qs, statuses, iterations, traces, rows, rest = packed
    results, start = [], 0
    for i, (message, info, wall, evaluation) in enumerate(rest):
        trace = traces[start : start + rows[i]].copy()
        start += rows[i]
        results.append(
            Result(
                q=qs[i].copy(),
                status=Status(statuses[i]),
                iterations=iterations[i],
                level_energy_trace=trace,
                message=message,
                info=info,
                wall_time_s=wall,
                evaluation=evaluation,
            )
        )
    return results


def _solve_chunk(key: int, queries: Sequence[Any]) -> tuple:
    solve = _INHERITED[key]
    return pack_results([solve(query) for query in queries])


def chunked(items: Sequence[Any], n_chunks: int) -> list[Sequence[Any]]:
    """``items`` cut into at most ``n_chunks`` contiguous chunks of near-equal length, in
    order (none empty)."""
    n_chunks = max(1, min(n_chunks, len(items)))
    size, extra = divmod(len(items), n_chunks)
    bounds, start = [], 0
    for i in range(n_chunks):
        stop = start + size + (i < extra)
        bounds.append((start, stop))
        start = stop
    return [items[a:b] for a, b in bounds if b > a]


class BatchPool:
    """Worker processes that answer queries with ``solve``, forked once.

    Args:
        solve: ``solve(query) -> Result``, e.g. a prepared solver's ``solve`` (prepared before
            the pool is opened, so that the workers inherit it).
        workers: Number of processes (1: no processes, the loop in this process).
        check: ``check(queries) -> queries``: every query of a batch checked (and made what
            ``solve`` takes) here, before any is solved, so that a bad one raises before a
            worker spends time on the batch (None: taken as given).

    Raises:
        ValueError: ``workers`` < 1, or more than one worker where ``fork`` is unavailable.
    """

    def __init__(
        self,
        solve: QuerySolve,
        workers: int = 2,
        check: Callable[[Sequence[Any]], Sequence[Any]] | None = None,
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.solve = solve
        self.check = check
        self.workers = workers
        self._key = id(self)
        self._pool: Any = None
        if workers > 1:
            if "fork" not in mp.get_all_start_methods():
                raise ValueError("workers > 1 needs the 'fork' start method (Linux, macOS)")
            _INHERITED[self._key] = solve
            # concurrent.futures rather than multiprocessing.Pool: a worker that dies (a
            # segfault, an out-of-memory kill) raises BrokenProcessPool instead of hanging
            self._pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"))

    def solve_many(self, queries: Sequence[Any]) -> list[Result]:
        """The result of every query, in order (as ``[solve(q) for q in queries]``), each
        checked first when the pool has a ``check``."""
        if self.check is not None:
            queries = self.check(queries)
        if self._pool is None or len(queries) < 2:
            return [self.solve(query) for query in queries]
        chunks = chunked(queries, self.workers * CHUNKS_PER_WORKER)
        parts = self._pool.map(_solve_chunk, [self._key] * len(chunks), chunks)
        return [result for part in parts for result in unpack_results(part)]

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        _INHERITED.pop(self._key, None)

    def __enter__(self) -> BatchPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def solve_many(solve: QuerySolve, queries: Sequence[Any], workers: int = 1) -> list[Result]:
    """``[solve(q) for q in queries]``, on ``workers`` processes forked for this call."""
    with BatchPool(solve, workers) as pool:
        return pool.solve_many(queries)
