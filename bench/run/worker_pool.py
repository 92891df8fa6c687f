"""Local worker processes with a per-solve time limit and crash isolation.

Each worker is a :mod:`multiprocessing` process that receives jobs over a pipe in batches,
one message each: a batch is one job, or, without a time limit, as many quick jobs of one
method variant and structure as take about :data:`BATCH_SECONDS` (measured on the group's
last batch). The worker solves a batch as the serial executor solves a run of one solver
(:func:`ikbench.bench.run.solve.solve_group`: every query timed, then every result judged)
and sends its rows back in one message, with their lines of the store, encoded there
(:func:`~ikbench.bench.run.store.encode_row`), and each job's harness seconds; it is sent
its next batch before it finishes the current one (:data:`IN_FLIGHT`), so that it does not
wait for the parent between batches. The parent, which shares the cores with the workers,
thus handles one message per batch and only writes the lines (measured on ``pose``: its CPU
time fell from 0.72 s to 0.35 s for 4000 solves).
A worker forked by the pool inherits the jobs, and is sent the jobs' indices alone; a worker
started otherwise (``spawn``) is sent the jobs, a robot (its Pinocchio model, most of a
job's bytes) crossing the pipe once per worker (:class:`MessageEncoder`). The workers
start together and the pool waits for all of them once. Each worker keeps its prepared solvers
(:data:`ikbench.bench.run.solve.SOLVERS`) and is given the jobs of one method variant and
structure while there are some (:class:`PendingJobs`), so that it prepares each once.
A worker runs its jobs in the order it was sent them and says, in memory it shares with the
parent, which job it is at, so the parent always knows which solve each worker is running,
and:

- a worker that dies (segfault in a native solver, ``os._exit``, killed from outside as an
  out-of-memory kill would) is replaced and its solve run once more on a fresh worker (the
  jobs waiting in its pipe, and those of its batch it had done but not sent, go back to the
  queue, unblamed); only
  a second death is recorded, as an ``error`` row against that solve (a solve that
  succeeds on the retry says so in its message);
- a solve that exceeds the time limit is recorded as a ``timeout`` row, its worker is
  killed and replaced, and the run goes on (under a time limit every batch is one job, so
  that the limit counts from the job's own start). A worker gets its first job once it is
  set up (plugins loaded, compiled kernels warm), so the limit counts the job, not the
  start-up of a process on a loaded machine.

Workers ignore SIGINT, so Ctrl-C reaches only the parent, which stops them (SIGTERM and
SIGHUP too: ``ikbench run`` turns them into the same interrupt). A worker whose parent dies,
by any signal, ``kill -9`` included, ends at once on Linux and within
:data:`ikbench.bench.processes.PARENT_POLL_S` elsewhere
(:func:`ikbench.bench.processes.start_child`).
"""

from __future__ import annotations

import contextlib
import copyreg
import importlib
import io
import multiprocessing as mp
import pickle
import signal
import time
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np

from ikbench.bench.processes import Parent, start_child
from ikbench.bench.run.job import Job, SolverKey, solver_key
from ikbench.bench.run.rows import warm_rows
from ikbench.bench.run.solve import GROUP_JOBS, SOLVERS, solve_group, unfinished
from ikbench.bench.run.store import encode_row
from ikbench.methods import load_plugins, register_method, registered_methods
from ikbench.methods.framework.warmup import ensure_warm, preload_imports
from ikbench.problems import Robot, Status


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
AGAIN = object()  # a job re-queued, unblamed: done in a batch whose worker died before sending


_RECEIVED: dict[str, Robot] = {}  # a worker's robots, by digest (MessageEncoder)


def _robot_in_full(digest: str, pickled: bytes) -> Robot:
    """A robot received in full (its own pickle), kept for the later messages."""
    robot = _RECEIVED[digest] = pickle.loads(pickled)
    return robot


def _robot_received(digest: str) -> Robot:
    """A robot this worker received in full before."""
    return _RECEIVED[digest]


_DTYPES: dict[str, np.dtype] = {}  # the dtypes of received arrays, by their text


def _array(data: bytes, dtype: str, shape: tuple[int, ...], writeable: bool) -> np.ndarray:
    """The array :func:`_reduce_array` pickled: the same bytes, dtype, shape and flag (a
    read-only one is a view of the received bytes, not a copy: the parent unpickles three
    arrays a row, and numpy's calls cost more than the few numbers)."""
    kind = _DTYPES.get(dtype)
    if kind is None:
        kind = _DTYPES[dtype] = np.dtype(dtype)
    array = np.frombuffer(data, kind)  # a dtype object: half the time of its text
    if array.shape != shape:
        array = array.reshape(shape)
    return array.copy() if writeable else array


def _reduce_array(array: np.ndarray) -> str | tuple[Any, ...]:
    """A small C-ordered array as its raw bytes (about half the time of numpy's own
    reduction for the few-element vectors of a job or a row); others as numpy does it."""
    if array.dtype.hasobject or array.dtype.names or not array.flags.c_contiguous:
        return array.__reduce_ex__(pickle.HIGHEST_PROTOCOL)
    return _array, (array.tobytes(), array.dtype.str, array.shape, bool(array.flags.writeable))


_DISPATCH = {**copyreg.dispatch_table, np.ndarray: _reduce_array}


def dumps(message: Any) -> bytes:
    """``message`` pickled, arrays by :func:`_reduce_array` (a worker's rows)."""
    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = _DISPATCH
    pickler.dump(message)
    return buffer.getvalue()


class _OncePickler(pickle.Pickler):
    """Pickles a message for one worker; a robot (with its Pinocchio model: most of a
    job's bytes) goes in full the first time only, then by its digest; arrays by
    :func:`_reduce_array`."""

    def __init__(self, file: io.BytesIO, sent: set[str]) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.sent: set[str] = sent
        self.new: set[str] = set()
        self.dispatch_table = {**_DISPATCH, Robot: self._reduce_robot}

    def _reduce_robot(self, robot: Robot) -> tuple:
        digest = robot.__reduce__()[1][1]  # (restore, (cls, digest, payload)), kept bytes
        if digest in self.sent or digest in self.new:
            return _robot_received, (digest,)
        self.new.add(digest)
        return _robot_in_full, (digest, pickle.dumps(robot, protocol=pickle.HIGHEST_PROTOCOL))


class MessageEncoder:
    """The bytes of the messages to one worker process (:class:`_OncePickler`); the
    worker reads them with ``Connection.recv``."""

    def __init__(self) -> None:
        self.sent: set[str] = set()

    def encode(self, message: Any) -> bytes:
        buffer = io.BytesIO()
        pickler = _OncePickler(buffer, self.sent)
        pickler.dump(message)
        self.sent |= pickler.new
        return buffer.getvalue()


READY = "ready"  # a worker's first message: set up, kernels loaded
START_TIMEOUT_S = 120.0  # the longest wait for a new worker's READY


def _worker_main(
    conn: Connection,
    setup: WorkerSetup,
    parent: Parent,
    jobs: Sequence[Job] | None = None,
    at: Any = None,
) -> None:
    """Worker loop: set up, send :data:`READY`, then receive batches (indices, jobs) (as
    :class:`MessageEncoder` writes them; ``jobs`` None: ``jobs[index]``, the jobs a forked
    worker inherited), solve each (:func:`solve_batch`) and send (indices, rows, the rows'
    store lines, the harness seconds of each job); ``None`` stops it. ``at`` (shared with
    the parent) holds the index of the job it is at."""
    start_child(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    SOLVERS.clear()  # a forked worker prepares its own solvers (its prepare times are its own)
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
        indices, sent = message
        batch = sent if sent is not None else [jobs[i] for i in indices]  # type: ignore[index]
        solved = solve_batch(batch, indices, at)
        rows = [solve.row for solve, _ in solved]
        lines = [encode_row(row) for row in rows]
        conn.send_bytes(dumps((indices, rows, lines, [seconds for _, seconds in solved])))


def solve_batch(jobs: Sequence[Job], indices: Sequence[int], at: Any = None) -> list[Any]:
    """(Solve, harness seconds) of each job, in order: each run of one solver key solved as
    a group (:func:`~ikbench.bench.run.solve.solve_group`: every query timed, then every
    result judged); ``at.value`` set to the index of the job at hand (None: not shared)."""
    solved: list[Any] = []
    start = 0
    while start < len(jobs):
        key, stop = solver_key(jobs[start]), start + 1
        while stop < len(jobs) and solver_key(jobs[stop]) == key:
            stop += 1
        run = indices[start:stop]
        note = (
            None if at is None else (lambda position, run=run: setattr(at, "value", run[position]))
        )
        solved += solve_group(jobs[start:stop], note)
        start = stop
    return solved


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


IN_FLIGHT = 2  # batches sent to a worker ahead of its rows, so that it never waits for the parent
BATCH_SECONDS = 0.03  # a batch of quick jobs holds about this much solving (without time limit)


@dataclass
class _Worker:
    """A worker process and the jobs it was sent, in order, in batches (one message each):
    it runs its head batch (since ``started``), the others wait in its pipe.

    Attributes:
        queue: The jobs sent and not answered, in order.
        batches: The sizes of the batches sent and not answered, in order.
        at: The index of the job it is at (shared with the process; -1 before its first).
    """

    process: Any
    conn: Connection
    queue: deque[tuple[int, Job]] = field(default_factory=deque)
    batches: deque[int] = field(default_factory=deque)
    started: float = 0.0
    group: SolverKey | None = None  # the solver key of its last job
    encoder: MessageEncoder = field(default_factory=MessageEncoder)
    inherited: bool = False  # forked with the jobs: a job is sent as its index alone
    at: Any = None

    @property
    def index(self) -> int | None:
        """The index of the job it runs (None when idle): in a batch of several, the one
        it says it is at."""
        return self.queue[self.running][0] if self.queue else None

    @property
    def job(self) -> Job | None:
        """The job it runs (None when idle)."""
        return self.queue[self.running][1] if self.queue else None

    @property
    def running(self) -> int:
        """The position in :attr:`queue` of the job it runs: the first, or in a head batch
        of several, the one whose index it says it is at."""
        if not self.batches or self.batches[0] == 1 or self.at is None:
            return 0
        at = self.at.value
        for position in range(self.batches[0]):
            if self.queue[position][0] == at:
                return position
        return 0

    def has_robot_of(self, job: Job) -> bool:
        """Whether the worker received ``job``'s robot already (its message is then small:
        a robot goes in full once per worker, :class:`MessageEncoder`), or has every job."""
        return self.inherited or job.problem.robot.__reduce__()[1][1] in self.encoder.sent


class PendingJobs:
    """The jobs not yet handed to a worker, by :func:`~ikbench.bench.run.job.solver_key`
    (the groups in the order of their first job, each in job order), so that each worker
    keeps to one method variant and structure while it has jobs and prepares it once."""

    def __init__(self, jobs: Sequence[Job]) -> None:
        self._groups: dict[SolverKey, deque[tuple[int, Job]]] = {}
        for index, job in enumerate(jobs):
            self._groups.setdefault(solver_key(job), deque()).append((index, job))

    def __bool__(self) -> bool:
        return bool(self._groups)

    @property
    def total(self) -> int:
        """Jobs left, of every group."""
        return sum(map(len, self._groups.values()))

    def take(
        self, group: SolverKey | None, busy: set[SolverKey]
    ) -> tuple[SolverKey, int, Job] | None:
        """The next job for a worker whose last job was of ``group``: the next of that
        group, else the first of a group no worker in ``busy`` has, else the next of the
        largest group; None when none is left."""
        if not self._groups:
            return None
        if group not in self._groups:
            free = (key for key in self._groups if key not in busy)
            largest = max(self._groups, key=lambda key: len(self._groups[key]))
            group = next(free, largest)
        queue = self._groups[group]
        index, job = queue.popleft()
        if not queue:
            del self._groups[group]
        return group, index, job

    def take_next_of(self, group: SolverKey | None) -> tuple[int, Job] | None:
        """The next job of ``group`` if any is left (None otherwise), taken."""
        queue = self._groups.get(group) if group is not None else None
        if group is None or not queue:
            return None
        taken = queue.popleft()
        if not queue:
            del self._groups[group]
        return taken

    def peek_next_of(self, group: SolverKey | None) -> Job | None:
        """The next job of ``group`` if any is left, not taken."""
        queue = self._groups.get(group) if group is not None else None
        return queue[0][1] if queue else None

    def put_back(self, index: int, job: Job) -> None:
        """A job to run again first (its worker died): at the head of its group."""
        key = solver_key(job)
        if key in self._groups:
            self._groups[key].appendleft((index, job))
        else:
            self._groups = {key: deque([(index, job)]), **self._groups}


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
        self._jobs: Sequence[Job] | None = None  # what a forked worker inherits
        self.encoded: dict[int, bytes] = {}  # job index -> its row's store line, from a worker
        self._job_seconds: dict[SolverKey, float] = {}  # a group's last seconds per job

    def _start_worker(self) -> _Worker:
        return self._start_workers(1)[0]

    def _start_workers(self, count: int) -> list[_Worker]:
        """``count`` new workers, started together and then awaited (their set-up runs in
        parallel). A forked worker inherits the jobs, and is then sent indices only, and the
        compiled kernels, loaded here first (:func:`ensure_warm`: about 0.5 s a process), and the
        modules the jobs' methods declare slow to import (:func:`preload_imports`)."""
        forked = self._context.get_start_method() == "fork" and self._jobs is not None
        if forked:  # loaded once here and inherited, not again in every (re)started worker
            with contextlib.suppress(Exception):  # a failing warm-up: each worker's own
                ensure_warm()  # (it dies starting, and its first job's row says so)
            preload_imports(self._method_names())
        started = []
        for _ in range(count):
            parent, child = self._context.Pipe()
            at = self._context.RawValue("q", -1)
            process = self._context.Process(
                target=_worker_main,
                args=(child, self.setup, Parent.here(), self._jobs if forked else None, at),
                daemon=True,
                name="ikbench-worker",
            )
            process.start()
            child.close()
            started.append(_Worker(process, parent, inherited=forked, at=at))
        for worker in started:
            _await_ready(worker.conn)
        return started

    def _method_names(self) -> list[str]:
        """The methods of the jobs this pool runs, each once."""
        jobs = self._jobs or ()
        return list({id(job.variant): job.variant.name for job in jobs}.values())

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
            self._stop(worker, kill=bool(worker.queue))
        self._pool = []

    def imap_unordered(self, jobs: Sequence[Job]) -> Iterator[tuple[int, dict[str, Any], float]]:
        """(job index, row, harness seconds from dispatch to row) per job, as they finish."""
        for finished in self.imap_batches(jobs):
            yield from finished

    def imap_batches(
        self, jobs: Sequence[Job]
    ) -> Iterator[list[tuple[int, dict[str, Any], float]]]:
        """:meth:`imap_unordered` in the lists that finish together (a worker's message, or
        what a death or a deadline settles)."""
        pending = PendingJobs(jobs)
        remaining = len(jobs)
        self._retried, self._jobs = {}, jobs
        self.encoded.clear()  # in place: a caller may hold the dict (ProcessExecutor)
        warm_rows(jobs)
        try:
            self._pool = self._start_workers(min(self.workers, len(jobs)))
            for worker in self._pool:
                self._dispatch(worker, pending)
            while remaining:
                for finished in self._collect(pending):
                    remaining -= len(finished)
                    yield finished
        finally:
            self._jobs = None
            self.close()

    def _dispatch(self, worker: _Worker, pending: PendingJobs) -> None:
        """Give an idle worker its next batch, then top it up to :data:`IN_FLIGHT` batches
        with the next jobs of the same group (method variant and structure) whose robot it
        has: such a message is small, so sending it never waits on a worker that is itself
        sending rows. A batch is one job, or as many quick jobs of the group as take about
        :data:`BATCH_SECONDS` (:meth:`_batch_size`)."""
        if not worker.batches:
            busy = {w.group for w in self._pool if w.queue and w.group is not None}
            taken = pending.take(worker.group, busy)
            if taken is None:
                return
            worker.group = taken[0]
            worker.started = time.perf_counter()
            self._send(worker, [(taken[1], taken[2]), *self._more(taken[0], pending, 1)])
        following_group = worker.group
        while following_group is not None and len(worker.batches) < IN_FLIGHT:
            following = pending.peek_next_of(following_group)
            if following is None or not worker.has_robot_of(following):
                return
            self._send(worker, self._more(following_group, pending, 0))

    def _more(self, group: SolverKey, pending: PendingJobs, have: int) -> list[tuple[int, Job]]:
        """The next jobs of ``group`` for a batch that has ``have`` already, taken."""
        batch = []
        for _ in range(self._batch_size(group, pending) - have):
            taken = pending.take_next_of(group)
            if taken is None:
                break
            batch.append(taken)
        return batch

    def _batch_size(self, group: SolverKey, pending: PendingJobs) -> int:
        """Jobs in the next batch of ``group``: one under a time limit (which counts each
        job from its own start) and until the group's time per job is known; else as many
        as take about :data:`BATCH_SECONDS`, at most
        :data:`~ikbench.bench.run.solve.GROUP_JOBS` and a worker's share of the jobs left
        of every group (so that the last jobs of the run are spread; while other groups
        have jobs, the other workers take those, and a group is not cut into ever smaller
        batches: with 30 ms batches instead of 10, 1000-1050 -> 540 messages for the 4000
        ``pose`` solves, the parent's CPU time 0.60 -> 0.46-0.50 s)."""
        seconds = self._job_seconds.get(group)
        if self.time_limit_s is not None or seconds is None:
            return 1
        share = -(-(pending.total + 1) // self.workers)
        return max(1, min(int(BATCH_SECONDS / max(seconds, 1e-9)), GROUP_JOBS, share))

    @staticmethod
    def _send(worker: _Worker, batch: list[tuple[int, Job]]) -> None:
        worker.queue.extend(batch)
        worker.batches.append(len(batch))
        indices = [index for index, _ in batch]
        if worker.inherited:  # the indices alone: no robot or array to look out for
            message = pickle.dumps((indices, None), protocol=pickle.HIGHEST_PROTOCOL)
        else:
            message = worker.encoder.encode((indices, [job for _, job in batch]))
        try:
            worker.conn.send_bytes(message)
        except OSError:  # it died (e.g. while starting): its sentinel tells, and its first
            pass  # job's row says so

    def _timeout(self) -> float | None:
        if self.time_limit_s is None:
            return None
        busy = [w.started for w in self._pool if w.queue]
        if not busy:
            return None
        return max(0.0, min(busy) + self.time_limit_s - time.perf_counter())

    def _collect(self, pending: PendingJobs) -> Iterator[list[tuple[int, dict[str, Any], float]]]:
        """Wait for rows, deaths or deadlines; yield what finished (a list per worker) and
        refill the workers."""
        busy = [w for w in self._pool if w.queue]
        waitables = [w.conn for w in busy] + [w.process.sentinel for w in busy]
        ready = set(wait(waitables, timeout=self._timeout()))
        now = time.perf_counter()
        for position, worker in enumerate(self._pool):
            if not worker.queue:
                continue
            outcome = self._finished(worker, ready, now)
            if outcome is None:
                continue
            finished = self._take(worker, outcome, now, pending)
            if not worker.process.is_alive():  # died or killed at the time limit: replace it
                if outcome[1]:  # it sent rows, then died: on a job after them (or later)
                    finished += self._after_death(worker, now, pending)
                self._stop(worker, kill=True)
                worker = self._pool[position] = self._start_worker()  # nothing prepared
            self._dispatch(worker, pending)  # first, so it works while the rows are handled
            if finished:
                yield finished

    def _take(
        self,
        worker: _Worker,
        outcome: tuple[list[tuple[int, Any, float]], bool],
        now: float,
        pending: PendingJobs,
    ) -> list[tuple[int, dict[str, Any], float]]:
        """The worker's first jobs settled by ``outcome`` (:meth:`_finished`): their rows,
        with their harness seconds; a job to run again (``RETRY``, ``AGAIN``) is queued
        again, at the head of its group."""
        settled, answered = outcome
        if answered:  # a batch answered: the next one in its pipe runs from here
            worker.batches.popleft()
            if worker.group is not None:
                self._job_seconds[worker.group] = (now - worker.started) / max(1, len(settled))
            worker.started = now
        finished, again = [], []
        for index, row, seconds in settled:
            taken = worker.queue.popleft()
            assert taken[0] == index, "a worker's jobs are settled in the order they were sent"
            if row is RETRY or row is AGAIN:
                again.append(taken)
            else:
                finished.append((index, row, seconds))
        if not answered:  # it died or was killed: what it was sent after goes back too, unblamed
            again += worker.queue
            worker.queue.clear()
        for index, job in reversed(again):  # in the order they were sent
            pending.put_back(index, job)
        return finished

    def _after_death(
        self, worker: _Worker, now: float, pending: PendingJobs
    ) -> list[tuple[int, dict[str, Any], float]]:
        """The rows a dead worker still had in its pipe, in order, then the death of the job
        it was running (in the first batch without rows); the jobs after that were not
        begun."""
        taken = []
        while worker.queue:
            sent = worker.conn.poll()  # rows, or the end of the pipe
            ready = {worker.conn} if sent else {worker.process.sentinel}
            outcome = self._finished(worker, ready, now)
            assert outcome is not None  # its process is dead: rows or a death
            taken += self._take(worker, outcome, now, pending)
            if not outcome[1]:
                break
        return taken

    def _finished(
        self, worker: _Worker, ready: set[Any], now: float
    ) -> tuple[list[tuple[int, Any, float]], bool] | None:
        """What became of this worker's head batch, if it finished, died or ran out of time:
        per job settled, in order, its index, its row (``RETRY`` when the job died for the
        first time, ``AGAIN`` for a job of the batch done before it, whose row was not sent)
        and its harness seconds; and whether the worker sent them. None while it runs."""
        assert worker.queue and worker.batches
        if worker.conn in ready:
            try:
                indices, rows, lines, seconds = worker.conn.recv()
            except (EOFError, OSError):
                pass  # died while sending: treated as a crash below
            else:
                expected = [index for index, _ in list(worker.queue)[: worker.batches[0]]]
                if indices != expected:
                    raise RuntimeError(f"worker sent the rows of jobs {indices}, not {expected}")
                for index, row, line in zip(indices, rows, lines, strict=True):
                    if index in self._retried:
                        note = f"run again after its worker died ({self._retried[index]})"
                        row["message"] = f"{row['message']}; {note}" if row["message"] else note
                    else:  # the row as the worker encoded it (the parent then need not)
                        self.encoded[index] = line
                return list(zip(indices, rows, seconds, strict=True)), True
        elapsed = now - worker.started
        index, job, running = worker.index, worker.job, worker.running
        assert index is not None and job is not None
        done_before = [(i, AGAIN, 0.0) for i, _ in list(worker.queue)[:running]]
        if worker.conn not in ready and worker.process.sentinel not in ready:
            if self.time_limit_s is not None and elapsed >= self.time_limit_s:
                worker.process.kill()
                worker.process.join(timeout=5)
                message = f"time limit of {self.time_limit_s:g} s exceeded; worker killed"
                timeout = unfinished(job, Status.TIMEOUT, message, elapsed).row
                return [*done_before, (index, timeout, elapsed)], False
            return None
        worker.process.join(timeout=5)
        death = exit_description(worker.process.exitcode)
        if index not in self._retried:
            self._retried[index] = death
            return [*done_before, (index, RETRY, elapsed)], False
        message = (
            f"worker process died during the solve ({death}), also when run again after a "
            f"first death ({self._retried[index]})"
        )
        return [
            *done_before,
            (index, unfinished(job, Status.ERROR, message, elapsed).row, elapsed),
        ], False
