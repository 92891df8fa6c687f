"""Where solves run: in this process, in local worker processes, or on a Dask cluster.

Every executor yields ``(job index, Solve)`` as solves finish (completion order) and keeps
the harness time of each solve in ``harness_time_s`` (seconds spent on the job in the
process that ran it: in the serial executor and the local workers its share of its group's
timing and judging passes; for a row the parent made, a timeout or a death, from its
dispatch), so that the harness overhead can be measured. Wall times in the rows
are always measured inside the worker around the solve alone
(:func:`ikbench.bench.run.solve.solve_job`).

Every executor also maps a plain function over items (:meth:`Executor.map`), for the work
around the solves (the reference solutions), on the same workers.

Problems pickle (the Pinocchio model included), so jobs ship the :class:`Problem` itself;
workers do not rebuild suites. Method classes travel by reference, so workers must be able
to import them: :class:`WorkerSetup` re-loads the parent's plugins and registers the
parent's method classes in each worker.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from typing import Any, Protocol

import numpy as np

from ikbench.bench import processes
from ikbench.bench.processes import PARENT_ENV, process_pool, usable_cores
from ikbench.bench.run.job import Job, grouped_order, solver_key
from ikbench.bench.run.solve import GROUP_JOBS, Solve, solve_group, solve_job, unfinished
from ikbench.bench.run.store import encode_row
from ikbench.bench.run.worker_pool import WorkerPool, WorkerSetup
from ikbench.problems import Status
from ikbench.problems.exceptions import IkBenchError


class ExecutorError(IkBenchError):
    """Bad executor options (worker count, Dask address, time limit)."""


class Executor(Protocol):
    """Runs jobs and yields finished solves."""

    name: str
    workers: int
    harness_time_s: dict[int, float]

    def batches(self, jobs: Sequence[Job]) -> Iterator[list[tuple[int, Solve]]]:
        """(job index, Solve) of every job, in the lists that finish together (a group
        judged in one pass, a worker's message, a Dask task's chunk), each yielded as it
        finishes: a store writes each list in one write."""
        ...

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` for each item, in item order (``fn`` must pickle)."""
        ...

    def close(self) -> None:
        """Stop whatever processes the executor still holds (its maker calls it)."""
        ...


def _process_map(fn: Callable[[Any], Any], items: Sequence[Any], workers: int) -> Iterator[Any]:
    if workers <= 1 or len(items) <= 1:
        yield from map(fn, items)
        return
    with process_pool(workers) as pool:
        yield from pool.map(fn, items)


def solver_runs(jobs: Sequence[Job], order: Sequence[int]) -> Iterator[list[int]]:
    """``order`` cut into runs of consecutive jobs of one solver key, at most
    :data:`~ikbench.bench.run.solve.GROUP_JOBS` long."""
    run: list[int] = []
    run_key = None
    for index in order:
        key = solver_key(jobs[index])
        if run and (key != run_key or len(run) >= GROUP_JOBS):
            yield run
            run = []
        run_key = key
        run.append(index)
    if run:
        yield run


class SerialExecutor:
    """Solves in this process, one after the other (the reference for every other executor)."""

    name = "serial"
    workers = 1

    def __init__(self) -> None:
        self.harness_time_s: dict[int, float] = {}

    def batches(self, jobs: Sequence[Job]) -> Iterator[list[tuple[int, Solve]]]:
        """The solves grouped by method variant and structure
        (:func:`~ikbench.bench.run.job.grouped_order`, as a worker process runs them), a
        group at a time, as it finishes (the store gets every finished one; ``results.csv``
        is in job order). This process's solver cache
        (:data:`~ikbench.bench.run.solve.SOLVERS`, larger than the method variants times
        structures of any one suite) prepares each method variant and structure once, and
        a solver answers its queries one after the other, as in a user's loop, instead of
        taking turns with every other method on each problem (which measured a spring_zeta
        Panda query at 51 us instead of 42, and the harness at twice its time per solve).
        Up to :data:`~ikbench.bench.run.solve.GROUP_JOBS` jobs of one solver are timed
        before they are judged (:func:`~ikbench.bench.run.solve.solve_group`): a crash (a
        solve that ends the process) loses those of its group."""
        for run in solver_runs(jobs, grouped_order(jobs)):
            solved = solve_group([jobs[i] for i in run])
            for index, (solve, seconds) in zip(run, solved, strict=True):
                begun = time.perf_counter()  # the group's store lines, in one pass too
                solve.encoded = encode_row(solve.row)
                self.harness_time_s[index] = seconds + time.perf_counter() - begun
            yield [(index, solve) for index, (solve, _) in zip(run, solved, strict=True)]

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` for each item, here."""
        return map(fn, items)

    def close(self) -> None:
        """Nothing to stop."""


class ProcessExecutor:
    """Solves in ``workers`` local processes, with time limit and crash isolation.

    Args:
        workers: Number of worker processes.
        time_limit_s: Per-solve time limit in seconds, or None.
        setup: What each worker loads first (plugins, method classes).
    """

    name = "processes"

    def __init__(
        self,
        workers: int,
        *,
        time_limit_s: float | None = None,
        setup: WorkerSetup | None = None,
    ):
        self.workers = workers
        self.pool = WorkerPool(workers, time_limit_s=time_limit_s, setup=setup)
        self.harness_time_s: dict[int, float] = {}

    def batches(self, jobs: Sequence[Job]) -> Iterator[list[tuple[int, Solve]]]:
        """The solves as the workers' messages bring them."""
        encoded = self.pool.encoded  # each row's store line, as its worker made it
        for finished in self.pool.imap_batches(jobs):
            batch = []
            for index, row, elapsed in finished:
                self.harness_time_s[index] = elapsed
                batch.append((index, Solve.from_row(jobs[index], row, encoded.pop(index, None))))
            yield batch

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` for each item, in ``workers`` processes (no time limit)."""
        return _process_map(fn, items, self.workers)

    def close(self) -> None:
        """Stop the worker processes (each batch of solves stops them too)."""
        self.pool.close()


_APPLIED_SETUPS: set[int] = set()
CHUNK_JOBS = 16  # jobs per Dask task at most: a task costs the scheduler about a millisecond
TASKS_PER_WORKER = 4  # at least this many tasks per worker, so that the load stays balanced


def _dask_solve(setup: WorkerSetup, job: Job) -> tuple[dict[str, Any], float]:
    """Task run on a Dask worker: the row of one solve and the worker-side harness time."""
    start = time.perf_counter()
    key = hash((setup.plugins, tuple(sorted(setup.methods.items()))))
    if key not in _APPLIED_SETUPS:
        setup.apply()
        _APPLIED_SETUPS.add(key)
    row = solve_job(job).row
    return row, time.perf_counter() - start


def _dask_solve_chunk(
    setup: WorkerSetup, jobs: Sequence[Job]
) -> list[tuple[dict[str, Any], float] | str]:
    """Task run on a Dask worker: :func:`_dask_solve` for each job of a chunk; a job that
    fails outside ``solve_job`` gives its message, and the others still run."""
    out: list[tuple[dict[str, Any], float] | str] = []
    for job in jobs:
        try:
            out.append(_dask_solve(setup, job))
        except Exception as exc:
            out.append(f"{type(exc).__name__}: {exc}")
    return out


def chunk_sizes(n_jobs: int, workers: int) -> list[int]:
    """Sizes of the chunks ``n_jobs`` jobs are sent in: at most :data:`CHUNK_JOBS` jobs, and
    at least :data:`TASKS_PER_WORKER` chunks per worker when there are enough jobs."""
    size = max(1, min(CHUNK_JOBS, n_jobs // max(1, workers * TASKS_PER_WORKER)))
    full, rest = divmod(n_jobs, size)
    return [size] * full + ([rest] if rest else [])


NEVER_S = 10.0 * 365 * 24 * 3600  # a delay longer than any run, in seconds


@contextmanager
def local_cluster(workers: int = 2) -> Iterator[Any]:
    """A Dask LocalCluster on 127.0.0.1 only: ``workers`` processes of one thread, no
    dashboard, retries a task once after a worker death, keeps every nanny (which restarts
    its worker after each death) however often its worker dies, closed on exit.

    Its scheduler and nannies run in this process; each worker process watches this one
    and ends with it (:func:`ikbench.bench.processes.dask_setup`, a Dask preload loaded
    from its file, so that a worker starts without importing ikbench).
    """
    import dask
    from distributed import LocalCluster

    config = {
        "distributed.scheduler.allowed-failures": 1,
        # after a worker's removal Dask waits this long and, if no worker of that name is on
        # the scheduler at that moment, closes its nanny for good: a worker that crashes
        # again and again (a segfaulting method) is often between a death and its restart
        # then, and the cluster lost its workers one by one; the nannies restart them
        "distributed.deploy.lost-worker-timeout": NEVER_S,
    }
    with (
        dask.config.set(config),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            scheduler_port=0,
            dashboard_address=None,
            worker_dashboard_address=None,
            # the scheduler's HTTP endpoints (health, metrics) on a free port, not on
            # Dask's 8787, which another cluster (a second run, a notebook's) may hold
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            # how long a nanny waits for the worker it (re)starts: after a crash, a fresh
            # interpreter on a loaded machine took over 30 s, and the nanny then closed for
            # good; orphans are not a concern (each worker watches this process)
            death_timeout="600s",
            silence_logs=40,
            env={PARENT_ENV: str(os.getpid())},
            preload=[processes.__file__],  # stdlib only: loaded without importing ikbench
        ) as cluster,
    ):
        yield cluster


POLL_S = 1.0  # how often a wait for Dask futures looks at the cluster
NO_WORKER_TIMEOUT_S = 120.0  # a cluster without any worker for this long ends the run


class NoDaskWorkerError(ExecutorError):
    """The Dask cluster has had no worker for :data:`NO_WORKER_TIMEOUT_S` while solves were
    pending (every worker died and none was restarted): the run stops instead of waiting
    for ever, keeping the finished solves for ``--resume``."""


def _watch_workers(client: Any, since: float | None) -> float | None:
    """When the cluster was first seen without a worker (None while it has one); raises
    :class:`NoDaskWorkerError` once that lasts :data:`NO_WORKER_TIMEOUT_S`."""
    if client.scheduler_info().get("workers"):
        return None
    now = time.monotonic()
    since = now if since is None else since
    if now - since >= NO_WORKER_TIMEOUT_S:
        raise NoDaskWorkerError(
            f"the Dask cluster at {client.scheduler.address} has had no worker for "
            f"{NO_WORKER_TIMEOUT_S:g} s with solves pending; the finished ones are stored"
        )
    return since


def finished_futures(client: Any, futures: Sequence[Any]) -> Iterator[Any]:
    """The futures as they finish (any order), never waiting on a cluster that has lost
    every worker (:class:`NoDaskWorkerError`)."""
    from distributed import wait

    pending = set(futures)
    idle_since: float | None = None
    while pending:
        try:
            done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            idle_since = _watch_workers(client, idle_since)
            continue
        idle_since = None
        yield from done


def result_of(client: Any, future: Any) -> Any:
    """``future.result()``, never waiting on a cluster that has lost every worker."""
    for finished in finished_futures(client, [future]):
        return finished.result()
    raise AssertionError("unreachable")


class DaskExecutor:
    """Solves as tasks on a Dask distributed cluster.

    Args:
        address: Scheduler address, or ``local`` to start a LocalCluster on 127.0.0.1 for
            the run (closed afterwards).
        workers: Workers of the local cluster (one thread each); ignored for an address.
        setup: What each worker loads before its first solve.

    A worker that dies while solving is restarted by its nanny and the task retried; when
    the scheduler gives up (``KilledWorker``, after ``distributed.scheduler.allowed-failures``
    + 1 deaths; 1 + 1 on the local cluster), the task may only have been queued on a worker
    that another task killed, so each of its solves is run once more, alone on the cluster,
    after the others; only a solve that kills its worker again becomes an ``error`` row.

    Solves are sent in chunks (:func:`chunk_sizes`): a task costs the scheduler far more
    than a sub-millisecond solve. The chunks follow
    :func:`~ikbench.bench.run.job.grouped_order`, so that a chunk holds jobs of one method
    variant and structure, which its worker prepares once (each Dask worker process keeps
    its prepared solvers from task to task).
    """

    name = "dask"

    def __init__(self, address: str, *, workers: int = 2, setup: WorkerSetup | None = None):
        self.address = address
        self.workers = workers
        self.setup = setup or WorkerSetup.from_parent()
        self.harness_time_s: dict[int, float] = {}

    def _client(self, stack: ExitStack) -> Any:
        from distributed import Client

        if self.address != "local":
            client = stack.enter_context(Client(self.address, timeout="30s"))
            self.workers = len(client.scheduler_info().get("workers", {}))
            return client
        cluster = stack.enter_context(local_cluster(self.workers))
        return stack.enter_context(Client(cluster))

    def batches(self, jobs: Sequence[Job]) -> Iterator[list[tuple[int, Solve]]]:
        """The solves a chunk (one Dask task) at a time; a job run alone after a killed
        worker, by itself."""
        from distributed import KilledWorker

        with ExitStack() as stack:
            client = self._client(stack)
            futures: dict[Any, list[int]] = {}
            order, start = grouped_order(jobs), 0
            for size in chunk_sizes(len(jobs), self.workers):
                indices = order[start : start + size]
                futures[self._submit_chunk(client, indices, jobs)] = indices
                start += size
            suspects: list[int] = []
            try:
                for future in finished_futures(client, list(futures)):
                    indices = futures[future]
                    try:
                        outcomes = future.result()
                    except KilledWorker:  # maybe only queued on a worker another task killed
                        suspects.extend(indices)
                        continue
                    except Exception as exc:  # the task failed outside the solves
                        outcomes = [f"{type(exc).__name__}: {exc}"] * len(indices)
                    yield [
                        self._failed(index, jobs[index], outcome)
                        if isinstance(outcome, str)
                        else self._finished(index, jobs[index], outcome)
                        for index, outcome in zip(indices, outcomes, strict=True)
                    ]
                for index in sorted(suspects):
                    yield [self._alone(client, index, jobs[index])]
            finally:
                client.cancel(list(futures))

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` for each item, as tasks on the cluster."""
        with ExitStack() as stack:
            client = self._client(stack)
            futures = client.map(fn, list(items), pure=False)
            try:
                for future in futures:
                    yield result_of(client, future)
            finally:
                client.cancel(futures)

    def close(self) -> None:
        """Nothing to stop: each batch of solves connects (and starts a local cluster) for
        itself, and closes it."""

    def _submit_chunk(self, client: Any, indices: list[int], jobs: Sequence[Job]) -> Any:
        chunk = [jobs[i] for i in indices]
        key = f"ikbench-{indices[0]}-{indices[-1]}"
        return client.submit(_dask_solve_chunk, self.setup, chunk, pure=False, key=key)

    def _submit(self, client: Any, index: int, job: Job, suffix: str = "") -> Any:
        return client.submit(
            _dask_solve, self.setup, job, pure=False, key=f"ikbench-{index}{suffix}"
        )

    def _finished(
        self, index: int, job: Job, result: tuple[dict[str, Any], float]
    ) -> tuple[int, Solve]:
        row, self.harness_time_s[index] = result
        return index, Solve.from_row(job, row)

    def _failed(self, index: int, job: Job, message: str) -> tuple[int, Solve]:
        self.harness_time_s[index] = np.nan
        return index, unfinished(job, Status.ERROR, message, np.nan)

    def _alone(self, client: Any, index: int, job: Job) -> tuple[int, Solve]:
        """Re-run a solve whose worker died, alone on the cluster, so the blame is exact."""
        from distributed import KilledWorker

        future = self._submit(client, index, job, "-alone")
        try:
            return self._finished(index, job, result_of(client, future))
        except KilledWorker as exc:
            message = f"Dask worker died during the solve, also when run alone ({exc})"
        except Exception as exc:
            message = f"{type(exc).__name__}: {exc}"
        return self._failed(index, job, message)


def make_executor(
    *,
    workers: int | None = None,
    dask: str | None = None,
    time_limit_s: float | None = None,
    plugins: Sequence[str] = (),
) -> Executor:
    """The executor the ``run`` options ask for.

    ``--time-limit`` without ``--workers`` runs one isolated worker process (a hung solve in
    this process could not be stopped). ``--dask`` with ``--time-limit`` is refused.

    Raises:
        ExecutorError: bad worker count or time limit, or a combination not supported.
    """
    if workers is not None and workers < 1:
        raise ExecutorError(f"--workers must be >= 1, got {workers}")
    if time_limit_s is not None and not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ExecutorError(
            f"--time-limit must be a positive, finite number of seconds, got {time_limit_s}"
        )
    setup = WorkerSetup.from_parent(plugins)
    if dask is not None:
        if time_limit_s is not None:
            raise ExecutorError(
                "--time-limit is not supported with --dask (a Dask task cannot be killed); "
                "use --workers N for per-solve time limits"
            )
        if not dask.strip():
            raise ExecutorError("--dask needs a scheduler address or 'local'")
        return DaskExecutor(dask.strip(), workers=workers or 2, setup=setup)
    if workers is None and time_limit_s is None:
        return SerialExecutor()
    return ProcessExecutor(workers or 1, time_limit_s=time_limit_s, setup=setup)


def executor_metadata(executor: Executor, time_limit_s: float | None = None) -> dict[str, Any]:
    """``executor``, ``workers``, ``cores`` and a warning when workers exceed the cores."""
    cores = usable_cores()
    meta: dict[str, Any] = {
        "executor": executor.name,
        "workers": executor.workers,
        "cores": cores,
        "time_limit_s": time_limit_s,
    }
    if executor.name == "dask":
        meta["dask_address"] = getattr(executor, "address", "")
    local = executor.name != "dask" or meta.get("dask_address") == "local"
    if local and executor.workers > cores:
        meta["timing_warning"] = (
            f"{executor.workers} workers on {cores} cores: solves competed for CPU, "
            "so wall times are inflated"
        )
    return meta
