"""Prepared solvers in the harness: each method variant and structure prepared once per
process outside the timer, every start a query; per-solve methods set up as before."""

from __future__ import annotations

import argparse
import pickle
from collections import Counter
from pathlib import Path

import numpy as np
import prepared_methods
import pytest
from _plugin_sources import sandbox_registry
from prepared_methods import events

from ikbench.bench.cli import overhead as overhead_cli
from ikbench.bench.cli.listing import main as list_main
from ikbench.bench.run.batch import run_jobs
from ikbench.bench.run.executors import ProcessExecutor, SerialExecutor
from ikbench.bench.run.job import Attempts, Job, grouped_order, solver_key
from ikbench.bench.run.solve import GROUP_JOBS, SOLVERS, SolverCache, status_of
from ikbench.bench.run.worker_pool import BATCH_SECONDS, MessageEncoder, PendingJobs, WorkerPool
from ikbench.methods import parse_method_spec
from ikbench.methods.framework.prepared import PER_SOLVE, PREPARED
from ikbench.problems import Problem, Result, Status, build_suite

__all__ = ("sandbox_registry",)
prepared_methods.register()
ROBOTS = ("panda", "ur5")
PROBLEMS_PER_ROBOT = 3
RESTARTS = 2


@pytest.fixture(scope="module")
def problems() -> list[Problem]:
    """Pose problems, problem-major as a plan gives them: one structure per robot."""
    return list(build_suite("pose", PROBLEMS_PER_ROBOT, robots=list(ROBOTS)))


@pytest.fixture(autouse=True)
def fresh_solvers() -> None:
    """Every test starts with no prepared solver in this process."""
    SOLVERS.clear()


def _jobs(problems: list[Problem], spec: str, restarts: int = 0) -> list[Job]:
    variant = parse_method_spec(spec)
    return [Job(p, variant, "pose", attempts=Attempts(restarts=restarts)) for p in problems]


def test_a_structure_is_prepared_once_and_queried_for_every_problem_and_restart(
    problems: list[Problem], tmp_path: Path
) -> None:
    log = tmp_path / "log"
    jobs = _jobs(problems, f"test_counts_prepares:log={log}", RESTARTS)
    solves = run_jobs(jobs, quiet=True, executor=SerialExecutor())
    logged = events(log)
    prepares = Counter(robot for event, _, robot in logged if event == "prepare")
    assert prepares == dict.fromkeys(ROBOTS, 1)
    queries = [event for event, _, _ in logged if event == "query"]
    assert len(queries) == len(jobs) * (RESTARTS + 1)  # every start a query, none skipped
    assert all(s.row["restarts"] == RESTARTS for s in solves)
    assert {s.row["solver_split"] for s in solves} == {PREPARED}
    built = [s.row["prepare_time_s"] > 0 for s in solves]
    robots = [job.problem.robot.name for job in jobs]
    first = [robots.index(robot) == i for i, robot in enumerate(robots)]
    assert built == first  # only the first job of each structure built its solver


@pytest.mark.slow
def test_each_worker_prepares_a_structure_at_most_once(
    problems: list[Problem], tmp_path: Path
) -> None:
    log = tmp_path / "log"
    jobs = _jobs(problems, f"test_counts_prepares:log={log}", RESTARTS)
    solves = run_jobs(jobs, quiet=True, executor=ProcessExecutor(2))
    prepares = Counter((pid, robot) for event, pid, robot in events(log) if event == "prepare")
    assert set(prepares.values()) == {1}
    assert {robot for _, robot in prepares} == set(ROBOTS)
    assert [s.job for s in solves] == jobs  # job order, whatever the workers did
    assert sum(s.row["prepare_time_s"] > 0 for s in solves) == len(prepares)


def test_the_timer_excludes_the_prepare_and_prepare_time_holds_it(
    problems: list[Problem], tmp_path: Path
) -> None:
    sleep_s = 0.3
    spec = f"test_counts_prepares:log={tmp_path / 'log'},sleep={sleep_s}"
    same_robot = [problems[0], problems[len(ROBOTS)]]
    assert same_robot[0].robot.name == same_robot[1].robot.name
    first, second = run_jobs(_jobs(same_robot, spec), quiet=True)
    assert first.row["prepare_time_s"] >= sleep_s
    assert first.row["wall_time_s"] < sleep_s / 3  # generous: a query that returns q0
    assert second.row["prepare_time_s"] == 0.0  # the same structure: no sleep again
    assert second.row["wall_time_s"] < sleep_s / 3


def test_a_per_solve_method_is_a_fresh_instance_prepared_before_every_solve(
    problems: list[Problem], tmp_path: Path
) -> None:
    log = tmp_path / "log"
    jobs = _jobs(problems, f"test_counts_begins:log={log}", RESTARTS)
    solves = run_jobs(jobs, quiet=True)
    logged = [event for event, _, _ in events(log)]
    # a fresh instance for every start (solve1 each time), prepare() before each solve
    assert logged == ["begin", "solve1"] * (len(jobs) * (RESTARTS + 1))
    assert {s.row["solver_split"] for s in solves} == {PER_SOLVE}
    assert all(s.row["prepare_time_s"] >= 0 for s in solves)


def test_a_failing_prepare_structure_is_an_error_row_and_the_run_goes_on(
    problems: list[Problem], tmp_path: Path
) -> None:
    log = tmp_path / "log"
    spec = f"test_counts_prepares:log={log},fail=True"
    jobs = [*_jobs(problems[:2], spec, RESTARTS), *_jobs(problems[:1], "test_counts_begins")]
    solves = run_jobs(jobs, quiet=True)
    for solve in solves[:2]:
        assert solve.row["status"] == Status.ERROR
        assert "RuntimeError: no structure today" in solve.row["message"]
        assert solve.row["wall_time_s"] == 0.0 and solve.row["restarts"] == 0
    assert solves[2].row["status"] == Status.MAX_ITER  # the next method still runs
    assert len(SOLVERS) == 0  # a failed build is not kept, nor a per-solve method


def test_rows_keep_the_job_order_while_jobs_run_grouped_by_structure(
    problems: list[Problem], tmp_path: Path
) -> None:
    variants = [f"test_counts_begins:log={tmp_path / 'a'}", "test_counts_begins"]
    jobs = [j for p in problems for j in (_jobs([p], variants[0])[0], _jobs([p], variants[1])[0])]
    order = grouped_order(jobs)
    keys = [solver_key(jobs[i]) for i in order]
    assert sorted(order) == list(range(len(jobs)))
    assert len(dict.fromkeys(keys)) == 2 * len(ROBOTS)  # one group per variant and robot
    assert keys == sorted(keys, key=list(dict.fromkeys(keys)).index)  # contiguous groups
    solves = run_jobs(jobs, quiet=True)
    assert [s.job for s in solves] == jobs
    assert [s.row["problem_id"] for s in solves] == [j.problem.id for j in jobs]


def test_the_solver_cache_is_bounded_and_drops_the_least_recently_used(
    problems: list[Problem],
) -> None:
    cache = SolverCache(size=1)
    panda, ur5 = _jobs([problems[0], problems[1]], "test_counts_prepares")
    assert panda.problem.robot.name != ur5.problem.robot.name
    assert cache.solver(panda, solver_key(panda))[1] > 0
    assert cache.solver(panda, solver_key(panda))[1] == 0.0
    cache.solver(ur5, solver_key(ur5))
    assert len(cache) == 1 and cache.built == 2
    cache.solver(panda, solver_key(panda))
    assert cache.built == 3  # panda was dropped, so it is built again


def test_the_most_recent_solver_is_found_again_only_while_the_cache_keeps_it(
    problems: list[Problem],
) -> None:
    panda = _jobs([problems[0]], "test_counts_prepares")[0]
    key = solver_key(panda)
    kept = SolverCache(size=4)
    first = kept.solver(panda, key)[0]
    assert kept.solver(panda, key) == (first, 0.0) and kept.built == 1
    kept.clear()
    assert kept.solver(panda, key)[1] > 0 and kept.built == 2  # forgotten with the rest
    none_kept = SolverCache(size=0)
    for _ in range(3):  # the same key object every time, and nothing kept: built each time
        none_kept.solver(panda, key)
    assert none_kept.built == 3 and len(none_kept) == 0


def test_a_method_status_given_as_text_becomes_the_status() -> None:
    def judged(status: object, converged: bool, finite: bool = True) -> Status:
        result = Result(q=np.zeros(1), status=status, iterations=1)  # type: ignore[arg-type]
        return status_of(result, converged, finite)

    assert judged("max_iter", False) is Status.MAX_ITER
    assert judged("error", True) is Status.ERROR
    assert judged("converged", False) is Status.UNVERIFIED
    assert judged(Status.CONVERGED, True) is Status.CONVERGED
    assert judged("max_iter", False, finite=False) is Status.DIVERGED
    with pytest.raises(ValueError):
        judged("finished", False)


def test_pending_jobs_keep_a_worker_on_its_structure(problems: list[Problem]) -> None:
    jobs = _jobs(problems, "test_counts_begins")
    pending = PendingJobs(jobs)
    first = pending.take(None, set())
    assert first is not None
    other = pending.take(None, {first[0]})  # a second worker takes another structure
    assert other is not None and other[0] != first[0]
    again = pending.take(first[0], {other[0]})
    assert again is not None and again[0] == first[0] and again[1] > first[1]


def test_a_group_is_cut_into_smaller_batches_only_at_the_end_of_the_run() -> None:
    """A worker's batch is the jobs of its group that take about BATCH_SECONDS, also when
    few of the group are left while others have jobs (the other worker takes those); only
    the run's last jobs are shared out between the workers."""
    problems = build_suite("pose", 40, robots=list(ROBOTS))
    jobs = _jobs(list(problems), "test_counts_begins")
    pool = WorkerPool(2)
    pending = PendingJobs(jobs)
    group, index, job = pending.take(None, set())
    pool._job_seconds[group] = BATCH_SECONDS / 1000  # quick: a batch is GROUP_JOBS long
    assert pool._batch_size(group, pending) == GROUP_JOBS
    assert len(pool._more(group, pending, 1)) == GROUP_JOBS - 1  # 8 of the 40 left
    assert pending.total == len(jobs) - GROUP_JOBS
    assert len(pool._more(group, pending, 0)) == 40 - GROUP_JOBS  # the rest, not half
    pending.put_back(index, job)
    assert pending.total == 40 + 1
    while pending.total > 3:
        group = pending.take(group, set())[0]
    pool._job_seconds[group] = BATCH_SECONDS / 1000
    assert pool._batch_size(group, pending) == 2  # the last 3 jobs: 2 for one worker


def test_list_says_which_split_each_method_uses(capsys: pytest.CaptureFixture) -> None:
    list_main(argparse.Namespace())
    out = capsys.readouterr().out
    assert "split: per-solve" in out
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("  test_counts_prepares:"))
    assert any(line.strip().startswith("split: prepared") for line in lines[header : header + 4])


def test_a_worker_gets_each_robot_in_full_once(problems: list[Problem]) -> None:
    jobs = _jobs(problems, "test_counts_begins")
    encoder = MessageEncoder()
    sizes = [len(encoder.encode((i, job))) for i, job in enumerate(jobs)]
    first = {job.problem.robot.name: i for i, job in reversed(list(enumerate(jobs)))}
    assert all(sizes[i] > 10_000 for i in first.values())  # the model goes once per robot
    assert all(size < 5_000 for i, size in enumerate(sizes) if i not in first.values())
    fresh = MessageEncoder()  # a new worker gets the robot in full again
    assert len(fresh.encode((0, jobs[-1]))) > 10_000
    reader = MessageEncoder()  # read in order, as a worker does
    decoded = [pickle.loads(reader.encode((i, job)))[1] for i, job in enumerate(jobs)]
    assert [d.problem.id for d in decoded] == [j.problem.id for j in jobs]
    assert all(d.problem.robot is j.problem.robot for d, j in zip(decoded, jobs, strict=True))


def test_overhead_without_a_suite_runs_a_small_slice() -> None:
    parser = argparse.ArgumentParser()
    overhead_cli.add_parser(parser.add_subparsers())
    default = overhead_cli._selection(parser.parse_args(["overhead"]))
    assert default.suite_names == [overhead_cli.DEFAULT_SUITE]
    assert default.count == overhead_cli.DEFAULT_COUNT
    chosen = overhead_cli._selection(parser.parse_args(["overhead", "--suite", "paper"]))
    assert chosen.suite_names == ["paper"] and chosen.count is None
    files = overhead_cli._selection(parser.parse_args(["overhead", "--problems", "mine.yaml"]))
    assert files.suite_names == [] and [str(f) for f in files.files] == ["mine.yaml"]


@pytest.mark.parametrize("count", ["0", "-3"])
def test_overhead_refuses_a_count_below_one_without_a_suite(
    count: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from ikbench.bench.cli import main

    assert main(["overhead", "--count", count, "--repeat", "1", "--quiet"]) == 2
    assert f"--count must be a positive number of problems, got {count}" in capsys.readouterr().err


def test_arrays_cross_the_pipe_with_their_dtype_shape_and_values() -> None:
    import pickle

    import numpy as np

    from ikbench.bench.run.worker_pool import dumps

    structured = np.array([(1.5, 2), (-0.0, 3)], dtype=[("x", "<f8"), ("y", "<i4")])
    frozen = np.array([0.5, -1.0, 2.0])
    frozen.flags.writeable = False  # a row's shared, read-only vectors (q0, targets)
    arrays = [np.arange(6.0).reshape(2, 3), np.array([-0.0, np.nan]), structured, np.eye(3).T]
    arrays += [frozen, np.zeros(0), np.arange(4, dtype=np.int32), np.array([True, False])]
    for array in arrays:
        back = pickle.loads(dumps(array))
        assert back.dtype == array.dtype and back.shape == array.shape
        assert back.tobytes() == array.tobytes()
        assert back.flags.writeable == array.flags.writeable
    first, second = pickle.loads(dumps([arrays[0], arrays[0].copy()]))
    first[0, 0] = 99.0  # two arrays received with the same values share nothing
    assert second[0, 0] == 0.0


def test_variant_columns_tell_apart_values_that_compare_equal() -> None:
    from ikbench.bench.run.rows import _values_key

    pairs = [({"a": (1,)}, {"a": (1.0,)}), ({"a": 0.0}, {"a": -0.0}), ({"a": [1]}, {"a": "[1]"})]
    for one, other in pairs:
        assert _values_key(one) != _values_key(other)
    assert _values_key({"a": [1], "b": 2.0}) == _values_key({"b": 2.0, "a": [1]})


def test_a_quick_job_is_timed_again_at_once_and_a_solvers_jobs_are_judged_after_its_queries(
    problems: list[Problem], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from prepared_methods import log_event

    import ikbench.bench.run.solve as solve_module

    log = tmp_path / "log"
    judge = solve_module.judge_outcome

    def logged_judge(job: Job, outcome: object, wall_time_s: float) -> object:
        log_event(str(log), "judge", job.problem)
        return judge(job, outcome, wall_time_s)

    monkeypatch.setattr(solve_module, "judge_outcome", logged_judge)
    variant = parse_method_spec(f"test_counts_prepares:log={log}")
    same_robot = problems[:: len(ROBOTS)]  # one structure
    plain = [Job(p, variant, "pose", attempts=Attempts(repeat=3)) for p in same_robot]
    solves = run_jobs(plain, quiet=True)
    sequence = [event for event, _, _ in events(log) if event != "prepare"]
    # one solver's jobs: each query and its timing runs, one job after the other, then the
    # verdicts (solve_group); a job on its own: its runs, then its verdict
    assert sequence == ["query"] * 3 * len(plain) + ["judge"] * len(plain)
    assert all(s.row["timing_runs"] == 3 for s in solves)
    log.unlink()
    (alone,) = run_jobs(plain[:1], quiet=True)
    assert [event for event, _, _ in events(log)] == ["query"] * 3 + ["judge"]
    assert alone.row["timing_runs"] == 3
    log.unlink()
    restarting = [Job(problems[0], variant, "pose", attempts=Attempts(restarts=1, repeat=2))]
    (solve,) = run_jobs(restarting, quiet=True)
    sequence = [event for event, _, _ in events(log) if event != "prepare"]
    # a start's verdict decides whether the next one runs: each is judged first, and the
    # timing run asks every start again afterwards
    assert sequence == ["query", "judge", "query", "judge", "query", "query"]
    assert solve.row["timing_runs"] == 2


def test_solver_runs_cut_the_grouped_order_by_solver_and_group_size(
    problems: list[Problem], monkeypatch: pytest.MonkeyPatch
) -> None:
    from ikbench.bench.run import executors

    monkeypatch.setattr(executors, "GROUP_JOBS", 2)
    plain = _jobs(problems, "spring_zeta") + _jobs(problems, "dls_nullspace")
    restarting = _jobs(problems[:1], "spring_zeta", restarts=1)
    jobs = plain + restarting
    order = grouped_order(jobs)
    runs = list(executors.solver_runs(jobs, order))
    assert [i for run in runs for i in run] == order  # every job once, in grouped order
    for run in runs:
        assert len({solver_key(jobs[i]) for i in run}) == 1 and len(run) <= 2
    assert max(len(run) for run in runs) == 2  # 4 Panda spring_zeta jobs: cut at GROUP_JOBS
    solves = run_jobs(jobs, quiet=True)  # the restarting job solved whole within its group
    assert solves[-1].row["max_restarts"] == 1 and solves[-1].job is restarting[0]
    assert [s.row["problem_id"] for s in solves] == [j.problem.id for j in jobs]


def test_a_solver_that_hands_back_its_own_buffers_gets_each_querys_own_row() -> None:
    same_robot = build_suite("pose", 6, robots=["panda"])  # one structure: one group
    jobs = _jobs(list(same_robot), "test_reuses_buffers")
    solves = run_jobs(jobs, quiet=True)  # timed as a group, then judged
    for job, solve in zip(jobs, solves, strict=True):
        x, y = job.problem.targets[0].position[:2]
        assert solve.row["q_final_rad"][0] == pytest.approx(x, rel=1e-11)
        assert solve.row["iterations"] == 1 + int(1000 * abs(y))


def test_a_structural_refusal_is_asked_once_per_group_and_one_of_values_for_every_job(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import dataclasses

    import numpy as np

    from ikbench.bench.run.solve import solve_group
    from ikbench.methods.framework.capabilities import Capabilities

    asked: list[str] = []
    refusal = Capabilities.refusal

    def counted(self: Capabilities, problem: Problem) -> str:
        asked.append(problem.id)
        return refusal(self, problem)

    monkeypatch.setattr(Capabilities, "refusal", counted)
    poses = build_suite("pose", count=5, robots=["panda"])  # one target each: structural
    rows = [s.row for s, _ in solve_group(_jobs(poses, "rtb_lm"))]
    assert asked == [poses[0].id] and all(r["status"] != "not_applicable" for r in rows)

    # the tool's position and its full pose on one frame: a one-pose library takes them only
    # where they agree, a value of each problem
    reachable = build_suite("reachable", size="quick", robots=["panda"])[:3]
    first = reachable[1].targets[0]
    moved = dataclasses.replace(first, position=np.asarray(first.position) + 0.05)
    reachable[1] = dataclasses.replace(reachable[1], targets=(moved, *reachable[1].targets[1:]))
    asked.clear()
    statuses = [s.row["status"] for s, _ in solve_group(_jobs(reachable, "rtb_lm"))]
    assert asked == [p.id for p in reachable]
    assert [s == "not_applicable" for s in statuses] == [False, True, False]


@pytest.mark.usefixtures("sandbox_registry")
def test_a_compiled_method_whose_warm_up_fails_leaves_a_run_with_workers_going(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # the parent loads the kernels before it forks; a failure there is each worker's own,
    # as before (it dies starting, and its jobs' rows say so), not the end of the run
    from ikbench.methods import registered_methods
    from ikbench.methods.framework import registry, warmup
    from ikbench.problems import paper_problems

    class BrokenKernel(registered_methods()["spring_zeta"]):  # type: ignore[misc, valid-type]
        name = "test_broken_kernel"

        def solve(self, problem: Problem) -> None:
            raise RuntimeError("broken kernel")

    registry.register_method(BrokenKernel, origin="a test")
    monkeypatch.setattr(warmup, "_CHECKED", [None])
    jobs = [Job(p, parse_method_spec("spring_zeta"), "paper") for p in paper_problems()[:2]]
    solves = run_jobs(jobs, quiet=True, executor=ProcessExecutor(2))
    assert [s.row["status"] for s in solves] == [Status.ERROR] * 2
    assert all("worker process died" in s.row["message"] for s in solves)


def _method_importing(
    module_source: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> list[Job]:
    """Jobs of a method registered now that declares, and imports in its solve, a module of
    ``module_source`` (put on the path here, and not imported yet); each row's message is
    the module's ``MESSAGE()``, if it has one. Skips where workers are not forked."""
    import multiprocessing
    import sys

    import numpy as np

    from ikbench.methods import MethodInfo
    from ikbench.methods.framework import registry
    from ikbench.problems import Result, paper_problems

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("workers are forked only where processes fork")
    (tmp_path / "declared_slow_module.py").write_text(module_source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "declared_slow_module", raising=False)

    class ImportsSlowly:
        name = "test_imports_slowly"
        parameters: dict = {}
        info = MethodInfo(imports=("declared_slow_module",))

        def solve(self, problem: Problem) -> Result:
            import declared_slow_module as module

            message = module.MESSAGE() if hasattr(module, "MESSAGE") else ""
            q0 = np.array(problem.q0)
            return Result(q=q0, status=Status.MAX_ITER, iterations=0, message=message)

    registry.register_method(ImportsSlowly, origin="a test")
    spec = parse_method_spec("test_imports_slowly")
    jobs = [Job(p, spec, "paper") for p in paper_problems()[:3]]
    return jobs


@pytest.mark.usefixtures("sandbox_registry")
def test_forked_workers_inherit_the_modules_their_methods_declare_slow_to_import(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # imported once, in the parent before it forks: each worker finds it imported there
    import os
    import sys

    source = "import os\nIMPORTED_IN = os.getpid()\n"
    source += "def MESSAGE():\n    return f'imported in {IMPORTED_IN}, solved in {os.getpid()}'\n"
    jobs = _method_importing(source, tmp_path, monkeypatch)
    messages = [s.row["message"] for s in run_jobs(jobs, quiet=True, executor=ProcessExecutor(2))]
    assert all(m.startswith(f"imported in {os.getpid()}, solved in ") for m in messages)
    assert f"solved in {os.getpid()}" not in " ".join(messages)  # in the workers
    monkeypatch.delitem(sys.modules, "declared_slow_module")


@pytest.mark.slow
@pytest.mark.usefixtures("sandbox_registry")
def test_a_slow_declared_import_does_not_count_against_the_time_limit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the Toolbox's import (0.5-1.4 s) counted in a worker's first Toolbox solve, and a
    # --time-limit of 0.5 s made every such solve a timeout; imported before the fork, no
    # worker pays it
    import sys

    jobs = _method_importing("import time\ntime.sleep(1.5)\n", tmp_path, monkeypatch)
    solves = run_jobs(jobs, quiet=True, executor=ProcessExecutor(1, time_limit_s=1.0))
    assert [s.row["status"] for s in solves] == [Status.MAX_ITER] * 3
    monkeypatch.delitem(sys.modules, "declared_slow_module")


def _same_values(row: dict, other: dict) -> list[str]:
    """The columns whose values differ (type, and bit for bit for floats and arrays)."""
    differ = [] if list(row) == list(other) else ["(the columns or their order)"]
    for name in row.keys() & other.keys():
        a, b = row[name], other[name]
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            alike = type(a) is type(b) and a.dtype == b.dtype and a.shape == b.shape
            same = alike and a.tobytes() == b.tobytes() and a.flags.writeable == b.flags.writeable
        elif isinstance(a, float) and a != a:
            same = isinstance(b, float) and b != b
        else:
            same = type(a) is type(b) and a == b
        if not same:
            differ.append(name)
    return differ


@pytest.mark.parametrize("suite", ["multilevel", "conflict", "unreachable", "pose"])
def test_a_row_from_its_template_is_the_row_built_column_by_column(suite: str) -> None:
    from ikbench.bench.run.rows import build_row, build_row_by_columns
    from ikbench.bench.run.solve import solve_job, unfinished

    variants = [parse_method_spec(m) for m in ("spring_zeta", "dls_nullspace:gain=0.5")]
    budget = Attempts(budget_s=0.002, restarts=1)
    jobs = [
        Job(problem, variant, suite, attempts=attempts)
        for problem in build_suite(suite, 2)
        for variant in variants
        for attempts in (Attempts(), budget)
    ]
    solves = [solve_job(job) for job in jobs]
    solves += [unfinished(job, Status.ERROR, "deliberate", 0.0) for job in jobs[::4]]
    assert {"error"} < {s.row["status"] for s in solves}  # solved rows too
    for solve in solves:
        result = solve.result
        assert result.evaluation is not None
        made = [
            build(solve.job, result, result.evaluation, result.wall_time_s, solve.row["status"])
            for build in (build_row, build_row_by_columns)
        ]
        assert _same_values(*made) == [], (solve.job.problem.id, solve.job.variant.label)
        assert made[0]["environment"] is not made[1]["environment"]
