"""Local worker processes with a per-solve time limit and crash isolation.

Each worker is a :mod:`multiprocessing` process that receives one job at a time over a pipe,
runs :func:`ikbench.bench.run.solve.solve_job` (which times the solve alone) and sends the row back.
The parent therefore always knows which solve each worker is running, so:

- a worker that dies (segfault in a native solver, ``os._exit``, killed from outside as an
  out-of-memory kill would) is replaced and its solve run once more on a fresh worker; only
  a second death is recorded, as an ``error`` row against that solve (a solve that
  succeeds on the retry says so in its message);
- a solve that exceeds the time limit is recorded as a ``timeout`` row, its worker is
  killed and replaced, and the run goes on. A worker gets its first job once it is set up
  (plugins loaded, compiled kernels warm), so the limit counts the job, not the start-up
  of a process on a loaded machine.

Workers ignore SIGINT, so Ctrl-C reaches only the parent, which stops them (SIGTERM and
SIGHUP too: ``ikbench run`` turns them into the same interrupt). A worker whose parent dies,
by any signal, ``kill -9`` included, ends at once on Linux and within
:data:`ikbench.bench.processes.PARENT_POLL_S` elsewhere
(:func:`ikbench.bench.processes.start_child`).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import signal
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from ikbench.bench.processes import Parent, start_child
from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job, unfinished
from ikbench.methods import load_plugins, register_method, registered_methods
from ikbench.methods.framework.warmup import ensure_warm
from ikbench.problems import Status


def class_path(cls: type) -> str:
    """``module:qualname`` of a class."""
    return f"{cls.__module__}:{cls.__qualname__}"


def import_class(path: str) -> Any:
    """The class at ``module:qualname``."""
    module_name, _, qualname = path.partition(":")
    obj: Any = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class WorkerSetup:
    """What a fresh worker process must load so that it knows every method of the parent.

    Attributes:
        plugins: Plugin specs, loaded with the parent's loader
            (:func:`ikbench.methods.load_plugins`: entry points, ``IKBENCH_PLUGINS`` and
            these modules).
        methods: ``name -> module:qualname`` of every method registered in the parent,
            imported after the plugins (a class whose module the worker cannot import
            stays unknown there, and its solves become ``error`` rows).
    """

    plugins: tuple[str, ...] = ()
    methods: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def from_parent(cls, plugins: Sequence[str] = ()) -> WorkerSetup:
        """The plugins given and every method class registered in this process."""
        methods = {name: class_path(c) for name, c in registered_methods().items()}
        return cls(tuple(plugins), methods)

    def apply(self) -> None:
        """Load the plugins, then register every method class still missing (idempotent)."""
        load_plugins(list(self.plugins))
        known = registered_methods()
        for name, path in self.methods.items():
            if name in known:
                continue
            try:
                register_method(import_class(path), origin=f"parent process ({path})")
            except Exception:  # the solve reports the unknown method
                continue


def exit_description(exitcode: int | None) -> str:
    """``killed by signal SIGSEGV`` or ``exit code 3``."""
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


RETRY = object()  # a job re-queued after its worker died


READY = "ready"  # a worker's first message: set up, kernels loaded
START_TIMEOUT_S = 120.0  # the longest wait for a new worker's READY


def _worker_main(conn: Connection, setup: WorkerSetup, parent: Parent) -> None:
    """Worker loop: set up, send :data:`READY`, then receive (index, job) and send
    (index, row); ``None`` stops it."""
    start_child(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    setup.apply()
    ensure_warm()
    conn.send(READY)
    while True:
        try:
            message = conn.recv()
        except EOFError:  # the parent is gone
            return
        if message is None:
            return
        index, job = message
        conn.send((index, solve_job(job).row))


def _await_ready(conn: Connection) -> None:
    """Wait until a new worker is set up (plugins loaded, compiled kernels warm), so that a
    job's time limit counts its solve and not the worker's start-up on a loaded machine. A
    worker that dies or hangs while starting is left to the first job it gets, whose
    row then says so."""
    try:
        if conn.poll(START_TIMEOUT_S):
            conn.recv()
    except (EOFError, OSError):
        pass


@dataclass
class _Worker:
    process: Any
    conn: Connection
    index: int | None = None
    job: Job | None = None
    started: float = 0.0


class WorkerPool:
    """``workers`` processes, one job each at a time, killed and replaced on timeout or death.

    Args:
        workers: Number of worker processes.
        time_limit_s: Per-solve limit in seconds (None: no limit).
        setup: What each worker loads before its first job.
        start_method: multiprocessing start method; default ``fork`` where available.
    """

    def __init__(
        self,
        workers: int,
        *,
        time_limit_s: float | None = None,
        setup: WorkerSetup | None = None,
        start_method: str | None = None,
    ):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        methods = mp.get_all_start_methods()
        # typeshed's BaseContext lacks Process; every concrete context has it
        self._context: Any = mp.get_context(start_method or ("fork" if "fork" in methods else None))
        self.workers = workers
        self.time_limit_s = time_limit_s
        self.setup = setup or WorkerSetup.from_parent()
        self._pool: list[_Worker] = []
        self._retried: dict[int, str] = {}  # job index -> how its first worker died

    def _start_worker(self) -> _Worker:
        parent, child = self._context.Pipe()
        process = self._context.Process(
            target=_worker_main,
            args=(child, self.setup, Parent.here()),
            daemon=True,
            name="ikbench-worker",
        )
        process.start()
        child.close()
        _await_ready(parent)
        return _Worker(process, parent)

    def _stop(self, worker: _Worker, *, kill: bool) -> None:
        if kill:
            worker.process.kill()
        else:
            try:
                worker.conn.send(None)
            except OSError:
                worker.process.kill()
        worker.process.join(timeout=5)
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join()
        worker.conn.close()

    def close(self) -> None:
        """Stop every worker (kill those still busy)."""
        for worker in self._pool:
            self._stop(worker, kill=worker.job is not None)
        self._pool = []

    def imap_unordered(self, jobs: Sequence[Job]) -> Iterator[tuple[int, dict[str, Any], float]]:
        """(job index, row, harness seconds from dispatch to row) per job, as they finish."""
        pending = list(enumerate(jobs))[::-1]
        remaining = len(jobs)
        self._retried = {}
        try:
            self._pool = [self._start_worker() for _ in range(min(self.workers, len(jobs)))]
            for worker in self._pool:
                self._dispatch(worker, pending)
            while remaining:
                for finished in self._collect(pending):
                    remaining -= 1
                    yield finished
        finally:
            self.close()

    def _dispatch(self, worker: _Worker, pending: list[tuple[int, Job]]) -> None:
        worker.index, worker.job = pending.pop() if pending else (None, None)
        if worker.job is not None:
            worker.started = time.perf_counter()
            worker.conn.send((worker.index, worker.job))

    def _timeout(self) -> float | None:
        if self.time_limit_s is None:
            return None
        busy = [w.started for w in self._pool if w.job is not None]
        if not busy:
            return None
        return max(0.0, min(busy) + self.time_limit_s - time.perf_counter())

    def _collect(
        self, pending: list[tuple[int, Job]]
    ) -> Iterator[tuple[int, dict[str, Any], float]]:
        """Wait for rows, deaths or deadlines; yield what finished and refill the workers."""
        busy = [w for w in self._pool if w.job is not None]
        waitables = [w.conn for w in busy] + [w.process.sentinel for w in busy]
        ready = set(wait(waitables, timeout=self._timeout()))
        now = time.perf_counter()
        for position, worker in enumerate(self._pool):
            if worker.job is None:
                continue
            row = self._finished(worker, ready, now)
            if row is None:
                continue
            assert worker.index is not None  # set with the job by _dispatch
            finished = (worker.index, row, now - worker.started)
            if row is RETRY:
                pending.append((worker.index, worker.job))
            if worker.process.is_alive():
                worker.job = None
            else:  # died or killed at the time limit: replace it
                self._stop(worker, kill=True)
                worker = self._pool[position] = self._start_worker()
            if row is not RETRY:
                yield finished
            self._dispatch(worker, pending)

    def _finished(self, worker: _Worker, ready: set[Any], now: float) -> Any:
        """The row this worker produced, if it finished, died or ran out of time; ``RETRY``
        when it died for the first time on this job."""
        job, elapsed = worker.job, now - worker.started
        assert job is not None and worker.index is not None
        if worker.conn in ready:
            try:
                row = worker.conn.recv()[1]
            except (EOFError, OSError):
                pass  # died while sending: treated as a crash below
            else:
                if worker.index in self._retried:
                    note = f"run again after its worker died ({self._retried[worker.index]})"
                    row["message"] = f"{row['message']}; {note}" if row["message"] else note
                return row
        elif worker.process.sentinel not in ready:
            if self.time_limit_s is not None and elapsed >= self.time_limit_s:
                worker.process.kill()
                worker.process.join(timeout=5)
                message = f"time limit of {self.time_limit_s:g} s exceeded; worker killed"
                return unfinished(job, Status.TIMEOUT, message, elapsed).row
            return None
        worker.process.join(timeout=5)
        death = exit_description(worker.process.exitcode)
        if worker.index not in self._retried:
            self._retried[worker.index] = death
            return RETRY
        message = (
            f"worker process died during the solve ({death}), also when run again after a "
            f"first death ({self._retried[worker.index]})"
        )
        return unfinished(job, Status.ERROR, message, elapsed).row
