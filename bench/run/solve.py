"""Solving one job: the query timed alone on a prepared solver, then judged by the common
evaluator; whatever happens (an exception, a malformed result, a timeout, a dead worker)
becomes a row.

Each process (the serial executor's, each worker's) keeps its prepared solvers
(:data:`SOLVERS`, :class:`SolverCache`): the first job of a method variant and problem
structure (:func:`ikbench.bench.run.job.solver_key`) builds the method and prepares it
(:func:`ikbench.methods.framework.prepared.prepare_solver`) outside the timer; that job's
row has the build time in ``prepare_time_s``, and later jobs, restarts and timing runs
query the same solver (``prepare_time_s`` 0). A per-solve method
(:class:`~ikbench.methods.framework.prepared.PerSolve`: no ``prepare_structure``) keeps
its instance too and has its ``prepare(problem)`` called before every start, outside the
timer, as before (its time is added to ``prepare_time_s``). The timer wraps
``solver.solve(problem)`` alone.
"""

from __future__ import annotations

import copy
import math
import statistics
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ikbench.bench.run.floor import run_floor
from ikbench.bench.run.job import REPEAT_BELOW_S, Job, SolverKey, solver_key
from ikbench.bench.run.rows import attempt_columns, build_row
from ikbench.methods import UnknownMethodError, get_method_class, method_origin
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.prepared import (
    PER_SOLVE,
    PREPARED,
    PerSolve,
    PreparedSolver,
    prepare_solver,
)
from ikbench.problems import Evaluation, Problem, Result, Status, evaluate
from ikbench.problems.evaluation import evaluate_finite
from ikbench.problems.sampling import random_configuration

_STATUSES: dict[str, Status] = {status.value: status for status in Status}


@dataclass
class Solve:
    """One finished solve: the job, the method's result and the row (with the verdict),
    and the row's store line when the executor encoded it with the row (None: not encoded
    yet; a line encoded before the row changed is stale: set it to None)."""

    job: Job
    result: Result
    row: dict[str, Any]
    encoded: bytes | None = None

    @classmethod
    def from_row(cls, job: Job, row: Mapping[str, Any], encoded: bytes | None = None) -> Solve:
        """The Solve of ``job`` whose row was made elsewhere (a worker, a resumed store);
        its result is rebuilt from the row (no trace, no info)."""
        status = row["method_status"]
        result = Result(
            q=np.asarray(row.get("q_final_rad", np.zeros(0)), dtype=float),
            status=_STATUSES.get(status) or Status(status),  # Status(...) costs about 2 us
            iterations=int(row["iterations"]),
            message=str(row.get("message") or ""),
            wall_time_s=float(row["wall_time_s"]),
        )
        return cls(job, result, dict(row), encoded)


def describe_method(job: Job) -> str:
    """``method 'label'``, plus ``(plugin ORIGIN)`` when a plugin registered the method."""
    origin = method_origin(job.variant.name)
    return f"method {job.variant.label!r}" + (f" (plugin {origin})" if origin else "")


_UNJUDGED = (Status.ERROR, Status.TIMEOUT, Status.NOT_APPLICABLE)


def status_of(result: Result, converged: bool, finite: bool) -> Status:
    """The harness status: ``converged`` only when the common evaluator says so."""
    if result.status in _UNJUDGED:
        return _as_status(result.status)
    if not finite:
        return Status.DIVERGED
    if converged:
        return Status.CONVERGED
    if result.status == Status.CONVERGED:
        return Status.UNVERIFIED
    return _as_status(result.status)


def _as_status(status: Any) -> Status:
    """``Status(status)``, without its cost (about 1 us) for what is a Status already."""
    return status if status.__class__ is Status else Status(status)


def judge(
    job: Job, result: Result, wall_time_s: float, evaluation: Evaluation | None = None
) -> Solve:
    """The Solve of a checked result: the common evaluator's verdict (``evaluation``: made
    already by the evaluator for this result) and the row."""
    result.wall_time_s = wall_time_s
    if evaluation is None:
        evaluation = evaluate(job.problem_for_start, result.q)
    result.evaluation = evaluation
    status = status_of(result, evaluation.converged, evaluation.finite)
    return Solve(job, result, build_row(job, result, evaluation, wall_time_s, str(status)))


def unfinished(job: Job, status: Status, message: str, wall_time_s: float) -> Solve:
    """The Solve of a job that produced no result (an exception, a malformed result, a
    timeout, a dead worker): status and message as given, judged at q0."""
    q0 = np.array(job.problem_for_start.q0, dtype=float)
    return judge(job, Result(q=q0, status=status, iterations=0, message=message), wall_time_s)


def checked_result(job: Job, result: Any, wall_time_s: float) -> Solve:
    """Judge whatever ``solve`` returned; malformed output becomes an ``error`` row
    (:func:`validated`)."""
    checked = validated(job, result)
    if isinstance(checked, str):
        return unfinished(job, Status.ERROR, checked, wall_time_s)
    return judge(job, checked, wall_time_s)


def validated(job: Job, result: Any) -> Result | str:
    """``result`` as the evaluator takes it (its q as a float array), or the message of the
    ``error`` row of a malformed one.

    A q of the wrong size or type, or a non-integer iteration count, is an ``error``; a
    non-finite q keeps the method's status (the verdict is ``diverged``) and the message
    says so. Messages name the method and, for a plugin method, the plugin.
    """
    return _validated(job, result)[0]


def _validated(job: Job, result: Any) -> tuple[Result | str, bool]:
    """:func:`validated`, and whether the result's q is finite (then of the robot's size)."""
    nq = job.problem.robot.nq
    if not isinstance(result, Result):
        return f"{describe_method(job)} returned {type(result).__name__}, not a Result", False
    try:
        q = np.asarray(result.q, dtype=float) if result.q is not None else np.zeros(0)
    except (TypeError, ValueError) as exc:
        return f"{describe_method(job)} returned a q that is not numeric: {exc}", False
    if q.shape != (nq,):
        return f"{describe_method(job)} returned q of shape {q.shape}, expected ({nq},)", False
    finite = all(map(math.isfinite, q.tolist()))
    if finite and not job.problem.robot.is_configuration(q):
        message = f"{describe_method(job)} returned a q that is not a configuration (a "
        return message + "(cos, sin) pair or a quaternion without unit norm)", False
    if not isinstance(result.iterations, int | np.integer) or result.iterations < 0:
        message = f"{describe_method(job)} returned iterations={result.iterations!r}, "
        return message + "not an int >= 0", False
    if result.status.__class__ is not Status:  # a plugin's text, or anything else
        status = _STATUSES.get(result.status) if isinstance(result.status, str) else None
        if status is None:
            known = ", ".join(_STATUSES)
            message = f"{describe_method(job)} returned status={result.status!r}, not one of "
            return message + known, False
        result.status = status
    trace = result.level_energy_trace
    if trace.__class__ is not np.ndarray or trace.size:
        checked_trace = _checked_trace(job, trace)
        if isinstance(checked_trace, str):
            return checked_trace, False
        result.level_energy_trace = checked_trace
    if result.message.__class__ is not str:
        result.message = "" if result.message is None else str(result.message)
    if not finite:
        bad = int(np.count_nonzero(~np.isfinite(q)))
        note = f"{describe_method(job)} returned a non-finite q ({bad} of {q.size} entries)"
        result.message = f"{result.message}; {note}" if result.message else note
    result.q = q
    return result, finite


def _checked_trace(job: Job, trace: Any) -> np.ndarray | str:
    """A result's ``level_energy_trace`` as a float array of one column per level (any
    number of rows; empty: none), or the message of the ``error`` row of a malformed one."""
    try:
        values = np.asarray(trace, dtype=float)
    except (TypeError, ValueError):
        return f"{describe_method(job)} returned a level_energy_trace that is not numeric"
    levels = job.problem.n_levels
    if values.size and (values.ndim != 2 or values.shape[1] != levels):
        message = f"{describe_method(job)} returned a level_energy_trace of shape {values.shape}, "
        return message + f"expected (rows, {levels}): one column per level"
    return values


@dataclass
class Evaluated:
    """A validated result (:func:`validated`) and the common evaluator's verdict on it,
    made before its row (:func:`solve_group`)."""

    result: Result
    evaluation: Evaluation


def judge_outcome(job: Job, outcome: Any, wall_time_s: float) -> Solve:
    """The Solve of one ``solve`` call: what it returned (or that, validated and evaluated
    already: :class:`Evaluated`), or the exception it raised."""
    if isinstance(outcome, Evaluated):
        return judge(job, outcome.result, wall_time_s, outcome.evaluation)
    if not isinstance(outcome, BaseException):
        return checked_result(job, outcome, wall_time_s)
    where = traceback.extract_tb(outcome.__traceback__)
    at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
    message = f"{type(outcome).__name__}: {outcome}{at}"
    if method_origin(job.variant.name):
        message = f"{describe_method(job)} raised {message}"
    return unfinished(job, Status.ERROR, message, wall_time_s)


def refused_solve(job: Job) -> Solve | None:
    """The ``not_applicable`` Solve of a job outside the method's declared capabilities (an
    ``error`` one if the method is unknown, e.g. a plugin a worker could not load), else
    None."""
    try:
        refusal = capabilities_of(get_method_class(job.variant.name)).refusal(job.problem)
    except UnknownMethodError as exc:
        return judge_outcome(job, exc, 0.0)
    if refusal:
        return unfinished(job, Status.NOT_APPLICABLE, f"{describe_method(job)} {refusal}", 0.0)
    return None


SOLVER_CACHE_SIZE = 512  # prepared solvers kept per process (least recently used dropped)


class SolverCache:
    """The prepared solvers of one process, keyed by :func:`solver_key`, the least recently
    used dropped beyond ``size`` (so that a long run's memory stays bounded).

    A solver is built (method instance, then
    :func:`~ikbench.methods.framework.prepared.prepare_solver` with the job's
    ``record_traces``) the first time a key is asked for;
    a failing build is not kept (the next job tries again), nor a ``per-solve`` one: a
    method without ``prepare_structure`` gets a fresh instance for every solve, as before.

    Attributes:
        size: Solvers kept at most.
        built: Solvers built so far (a cache miss each).
    """

    def __init__(self, size: int = SOLVER_CACHE_SIZE) -> None:
        self.size = size
        self.built = 0
        self._solvers: OrderedDict[SolverKey, PreparedSolver] = OrderedDict()
        # the key last asked for (the same object for a group's jobs) and its solver: found
        # without hashing the key again (its structure is a nested tuple)
        self._last: tuple[SolverKey, PreparedSolver] | None = None

    def __len__(self) -> int:
        return len(self._solvers)

    def clear(self) -> None:
        """Forget every solver (a new worker process starts empty)."""
        self._solvers.clear()
        self._last = None

    def solver(self, job: Job, key: SolverKey) -> tuple[PreparedSolver, float]:
        """(solver, s): the prepared solver of ``key`` and the seconds this call spent
        building it (0.0 when it was cached). Raises what building raises."""
        last = self._last
        if last is not None and last[0] is key:  # the most recently used already
            return last[1], 0.0
        solver = self._solvers.get(key)
        if solver is not None:
            self._solvers.move_to_end(key)
            self._last = key, solver
            return solver, 0.0
        start = time.perf_counter()
        solver = prepare_solver(
            job.variant.create(), job.problem_for_start, traces=job.record_traces
        )
        elapsed = time.perf_counter() - start
        self.built += 1
        if getattr(solver, "split", PREPARED) == PER_SOLVE:  # a fresh instance per solve:
            # a method without prepare_structure may keep state on self between calls
            return solver, elapsed
        self._solvers[key] = solver
        if len(self._solvers) > self.size:
            self._solvers.popitem(last=False)
        self._last = (key, solver) if key in self._solvers else None  # kept (size > 0)
        return solver, elapsed


SOLVERS = SolverCache()  # this process's prepared solvers


@dataclass
class Timed:
    """One timed query: what ``solve`` gave (a Result, an exception, or the Solve of a job
    that was refused or could not be prepared), its time, and the set-up outside the timer.

    Attributes:
        outcome: The Result (:class:`Evaluated` once the evaluator has judged it), the
            exception, or a finished :class:`Solve`.
        wall_time_s: Seconds of ``solver.solve(problem)`` alone (0.0 when not solved).
        prepare_time_s: Seconds outside the timer: building the solver (0.0 when reused)
            plus, for a per-solve method, its ``prepare(problem)``.
        split: The solver's split (``prepared`` / ``per-solve``; empty when none was made).
    """

    outcome: Any
    wall_time_s: float
    prepare_time_s: float = 0.0
    split: str = ""


def _timed_solve(job: Job, key: SolverKey, check_refusal: bool = True) -> Timed:
    """The query of ``job`` on this process's prepared solver of ``key`` (built outside the
    timer when missing; a per-solve method's ``prepare(problem)`` runs before the timer),
    ``solver.solve`` timed alone. A job the method cannot take (unless ``check_refusal`` is
    off) or a method that cannot be built or prepared gives its Solve (0 s)."""
    refused = refused_solve(job) if check_refusal else None
    if refused is not None:
        return Timed(refused, 0.0)
    problem = job.problem_for_start
    try:
        solver, prepare_s = SOLVERS.solver(job, key)
        if isinstance(solver, PerSolve):  # outside the timer: Method.prepare, as before
            begun = time.perf_counter()
            solver.begin(problem)
            prepare_s += time.perf_counter() - begun
    except Exception as exc:  # a method that cannot be built or prepared is an error row
        return Timed(judge_outcome(job, exc, 0.0), 0.0)
    _ = problem.structure  # computed once per problem (its solver's guard), before the timer
    start = time.perf_counter()
    outcome: Any
    try:
        outcome = solver.solve(problem)
    except Exception as exc:
        outcome = exc
    wall = time.perf_counter() - start
    return Timed(outcome, wall, prepare_s, str(getattr(solver, "split", "")))


def solve_start(job: Job, key: SolverKey | None = None) -> Solve:
    """One start of ``job``: ``job.problem_for_start`` asked of this process's prepared
    solver (:data:`SOLVERS`), timed around ``solver.solve`` alone; exceptions are recorded,
    never raised. A problem outside the method's capabilities is a ``not_applicable`` row,
    not a solve. The row's ``prepare_time_s`` and ``solver_split`` say what was set up."""
    return _judged(job, _timed_solve(job, solver_key(job) if key is None else key))


def _judged(job: Job, timed: Timed) -> Solve:
    """The Solve of one timed start (:func:`solve_start`)."""
    if isinstance(timed.outcome, Solve):
        return timed.outcome
    solve = judge_outcome(job, timed.outcome, timed.wall_time_s)
    solve.row["floor_time_per_iter_s"] = run_floor(job.problem_for_start)  # after the timer
    solve.row.update(prepare_time_s=timed.prepare_time_s, solver_split=timed.split)
    return solve


def restart_configuration(problem: Problem, attempt: int) -> np.ndarray:
    """The start of restart ``attempt`` (>= 1) of ``problem``: a configuration drawn within
    the limits from a generator seeded by the problem's hash, the same for every method."""
    seed = np.random.SeedSequence(int(problem.content_hash(), 16), spawn_key=(attempt,))
    return random_configuration(problem.robot, np.random.default_rng(seed))


MAX_STARTS = 10_000  # a budget's hard cap on starts


def _hopeless(solve: Solve) -> bool:
    """Whether another start cannot help: the method cannot take the problem, or failed
    before it began."""
    status = solve.row["status"]
    return status == Status.NOT_APPLICABLE or (
        status == Status.ERROR and solve.result.wall_time_s == 0
    )


def _best(solves: list[Solve]) -> Solve:
    """The verified solve, else the one with the lowest energies (level by level)."""
    for solve in solves:
        if solve.row["verified"]:
            return solve
    finite = [s for s in solves if np.all(np.isfinite(_level_energy(s)))]
    return min(finite, key=lambda s: tuple(_level_energy(s)), default=solves[-1])


def _level_energy(solve: Solve) -> np.ndarray:
    """The level energies of a solve judged here (:func:`judge` sets its evaluation)."""
    evaluation = solve.result.evaluation
    assert evaluation is not None, "a solve judged in this process has an evaluation"
    return np.asarray(evaluation.level_energy)


def _time_again(job: Job, first: list[Solve]) -> list[float]:
    """Solve times (s) of the job's first starts, run once more for timing: the same
    method set-up and timer as :func:`solve_start`, not judged again (the row is the first
    run's). A job the method cannot take takes 0 s again (its refusal depends on the
    problem's structure, not on the start)."""
    if first[0].row["status"] == Status.NOT_APPLICABLE:
        return [0.0] * len(first)
    key, times = solver_key(job), []
    for attempt in range(len(first)):
        start = None if attempt == 0 else restart_configuration(job.problem, attempt)
        started = job if start is None else job.starting_at(start)
        times.append(_timed_solve(started, key, check_refusal=False).wall_time_s)
    return times


def _starts(job: Job, count: int | None = None) -> list[Solve]:
    """Solves of the job from q0 and then from restarts, until one is verified, the budget
    is spent, the restarts are used up, or ``count`` starts are made."""
    attempts, spent, key = job.attempts, 0.0, solver_key(job)
    solves: list[Solve] = []
    unbounded = attempts.budget_s is not None and not attempts.restarts
    limit = count or (MAX_STARTS if unbounded else attempts.restarts + 1)
    while len(solves) < limit:
        start = None if not solves else restart_configuration(job.problem, len(solves))
        solves.append(solve_start(job if start is None else job.starting_at(start), key))
        spent += solves[-1].result.wall_time_s
        if count is None and (solves[-1].row["verified"] or _hopeless(solves[-1])):
            break
        if count is None and attempts.budget_s is not None and spent >= attempts.budget_s:
            break
    return solves


def _median(values: list[float]) -> float:
    """``np.median`` of a few floats, the same value (the middle one, or the mean of the
    middle two), without numpy's cost for a short list (about 20 us a call); NaN if any is
    NaN."""
    if any(math.isnan(v) for v in values):
        return math.nan
    return float(statistics.median(values))


@dataclass
class TimedJob:
    """A job without restarts, timed but not judged yet: its query's :class:`Timed` and its
    timing runs (s; the first is the query's own)."""

    job: Job
    timed: Timed
    times: list[float]


def time_single(job: Job, key: SolverKey | None = None, *, check_refusal: bool = True) -> TimedJob:
    """The query of a job without restarts, and its timing runs. The timing runs of a quick
    solve (:data:`REPEAT_BELOW_S`) follow the first one back to back, before it is judged,
    as ``timeit`` repeats a statement: the solver is asked the same query again while it is
    warm, as a user's loop asks its next one, instead of after the evaluator and the row
    builder have run through the caches (measured: a spring_zeta Panda query takes a median
    51 us cold after the harness's work, 38 us warm). The first, cold, run is one of them
    (the row's median and spread)."""
    key = solver_key(job) if key is None else key
    timed = _timed_solve(job, key, check_refusal)
    timed.outcome = _detached(timed.outcome)
    times = [timed.wall_time_s]
    if _quick(job, timed.wall_time_s) and not isinstance(timed.outcome, Solve):
        times += [
            _timed_solve(job, key, check_refusal=False).wall_time_s
            for _ in range(job.attempts.repeat - 1)
        ]
    return TimedJob(job, timed, times)


def _detached(outcome: Any) -> Any:
    """A Result that shares no array or object with its solver: a copy, with copies of its
    q, trace and info (after the timer). A prepared solver may hand back its own buffers,
    or the same Result every time; a group's results are judged after its later queries
    (:func:`solve_group`), which would have overwritten them. Values that are not numeric
    stay as they are, for :func:`checked_result` to report."""
    if not isinstance(outcome, Result):
        return outcome
    if outcome.__class__ is Result:  # its fields as they are (copy.copy's generic path
        detached = object.__new__(Result)  # costs about 10 us a query)
        detached.__dict__.update(outcome.__dict__)
    else:
        detached = copy.copy(outcome)
    for name in ("q", "level_energy_trace"):
        value = getattr(outcome, name)
        if isinstance(value, np.ndarray):
            if value.size:  # an empty one (the default trace) holds nothing to overwrite
                setattr(detached, name, value.copy())
        elif isinstance(value, list):
            setattr(detached, name, copy.deepcopy(value))
    if isinstance(outcome.info, dict):
        detached.info = dict(outcome.info)
    return detached


def _quick(job: Job, wall_time_s: float) -> bool:
    """Whether ``job`` is timed again (its repeat count, and below :data:`REPEAT_BELOW_S`)."""
    return job.attempts.repeat > 1 and wall_time_s < REPEAT_BELOW_S


def judge_single(timed: TimedJob) -> Solve:
    """The Solve of a job :func:`time_single` timed: judged, with its timing columns."""
    job, times = timed.job, list(timed.times)
    solve = _judged(job, timed.timed)
    if job.attempts.repeat <= 1:
        return solve
    if _quick(job, times[0]) and len(times) == 1:  # refused or not prepared: timed again
        times += [
            run[0] for run in (_time_again(job, [solve]) for _ in range(job.attempts.repeat - 1))
        ]
    return _with_totals(job, [solve], [[t] for t in times])


GROUP_JOBS = 32  # jobs of one solver timed one after the other before they are judged


def solve_group(
    jobs: Sequence[Job], at: Callable[[int], None] | None = None
) -> list[tuple[Solve, float]]:
    """Jobs of one method variant and structure (one
    :func:`~ikbench.bench.run.job.solver_key`): every query timed first, one after the
    other (:func:`time_single`), then every result evaluated (:func:`_evaluate_first`),
    then every row made (:func:`judge_single`), so that the solver runs its loop, the
    evaluator and the row builder theirs, each with its code and data in the caches
    (measured on the Panda ``pose`` queries of spring_zeta: the harness about a third less
    per solve than judging each query before the next). A job with restarts,
    whose next start waits for the verdict on the last, is solved whole in the first pass.
    The same rows as :func:`solve_job` one by one, in order, each with the harness seconds
    of its job (its share of the passes). ``at(position)`` is called before each job's
    turn in either pass (a worker process says there which job it is at, for the parent to
    blame the right one if it dies)."""
    key = solver_key(jobs[0]) if jobs else None
    first: list[TimedJob | Solve] = []
    seconds = []
    check = True  # whether each job's refusal is asked (else the first one's answer holds)
    refusal: str | None = None  # the group's structural refusal, once a job got it
    for position, job in enumerate(jobs):
        if at is not None:
            at(position)
        begun = time.perf_counter()
        if job.attempts.restarting:
            first.append(solve_job(job))
        elif refusal is not None:  # what refused_solve says of every job of the structure
            refused = unfinished(job, Status.NOT_APPLICABLE, refusal, 0.0)
            first.append(TimedJob(job, Timed(refused, 0.0), [0.0]))
        else:
            first.append(time_single(job, key, check_refusal=check))
            if check:
                check, refusal = _asked_again(first[-1])
        seconds.append(time.perf_counter() - begun)
    for position, done in enumerate(first):  # the evaluator's pass, then the rows'
        if isinstance(done, TimedJob) and isinstance(done.timed.outcome, Result):
            if at is not None:
                at(position)
            begun = time.perf_counter()
            _evaluate_first(done)
            seconds[position] += time.perf_counter() - begun
    solves = []
    for position, done in enumerate(first):
        if at is not None and isinstance(done, TimedJob):
            at(position)
        begun = time.perf_counter()
        solves.append(judge_single(done) if isinstance(done, TimedJob) else done)
        seconds[position] += time.perf_counter() - begun
    return list(zip(solves, seconds, strict=True))


def _evaluate_first(done: TimedJob) -> None:
    """Validate and evaluate a timed result now, for its row later (an outcome
    :class:`Evaluated`); a malformed one is left for the row's pass to report. Each pass
    over a group runs one part of the harness with its code and data at hand (measured on
    the ``pose`` groups: the evaluator and the row builder 84 -> 67 us a job)."""
    checked, finite = _validated(done.job, done.timed.outcome)
    if isinstance(checked, Result):
        problem = done.job.problem_for_start
        evaluation = (evaluate_finite if finite else evaluate)(problem, checked.q)
        done.timed.outcome = Evaluated(checked, evaluation)


def _asked_again(done: TimedJob | Solve) -> tuple[bool, str | None]:
    """(whether the later jobs of this job's group are asked their refusal, the message of
    the refusal they all get, or None). When the method's declared refusal is structural,
    its answer on this job holds for every job of the structure: taken, the later jobs
    need not ask (about 10 us a job for a one-pose library, 20 for a foreign environment's
    check); refused, they are refused with the same message (an evaluation and a row each,
    not the check again)."""
    if not isinstance(done, TimedJob):
        return True, None
    outcome, job = done.timed.outcome, done.job
    refused = isinstance(outcome, Solve) and outcome.row["status"] == Status.NOT_APPLICABLE
    if isinstance(outcome, Solve) and not refused:  # not built: the next job tries again
        return True, None
    try:
        capabilities = capabilities_of(get_method_class(job.variant.name))
    except UnknownMethodError:
        return True, None
    if not capabilities.refusal_is_structural(job.problem):
        return True, None
    return False, outcome.result.message if refused else None


def solve_job(job: Job) -> Solve:
    """The whole job: solve ``job`` as its :class:`Attempts` say (every start, every timing
    run). The row is the verified start's (else the best one's), with the job's totals:
    ``wall_time_s`` and ``iterations`` over every start, ``restarts``,
    ``time_to_success_s`` (solve time until the verified start ended), and, for timing
    repeats, the median over the runs and their spread."""
    if not job.attempts.restarting:
        return judge_single(time_single(job))
    first = _starts(job)
    runs = [[s.result.wall_time_s for s in first]]
    if job.attempts.repeat > 1 and sum(runs[0]) < REPEAT_BELOW_S:
        runs += [_time_again(job, first) for _ in range(job.attempts.repeat - 1)]
    return _with_totals(job, first, runs)


def _with_totals(job: Job, first: list[Solve], runs: list[list[float]]) -> Solve:
    """The row of the best of a job's starts, with the job's totals over its starts
    (``first``) and its timing runs (``runs``: the starts' times, per run)."""
    best = _best(first)
    totals = [sum(run) for run in runs]
    success = (
        [sum(run[: first.index(best) + 1]) for run in runs] if best.row["verified"] else [math.nan]
    )
    iterations = sum(s.result.iterations for s in first)
    wall = _median(totals)
    best.row.update(
        iterations=iterations,
        prepare_time_s=sum(float(s.row["prepare_time_s"]) for s in first),
        wall_time_s=wall,
        time_per_iter_s=wall / iterations if iterations > 0 else math.nan,
        **attempt_columns(job, len(first) - 1, _median(success), totals),
    )
    return best
