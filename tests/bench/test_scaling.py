"""Executors, resumable runs, time limits and crash isolation."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
import scaling_methods
from _paths import REPO, TESTS_DIR

from ikbench.bench.cli import main
from ikbench.bench.measure.overhead import (
    format_overhead_table,
    measure_overhead,
    split_by_solver,
)
from ikbench.bench.measure.speed import available_variants
from ikbench.bench.results import TIMING_COLUMNS, results_frame
from ikbench.bench.run import executors, worker_pool
from ikbench.bench.run.batch import run_jobs
from ikbench.bench.run.executors import (
    CHUNK_JOBS,
    TASKS_PER_WORKER,
    DaskExecutor,
    ExecutorError,
    ProcessExecutor,
    SerialExecutor,
    chunk_sizes,
    local_cluster,
    make_executor,
)
from ikbench.bench.run.job import Job, row_key, solver_key
from ikbench.bench.run.store import STORE_NAME, ResultStore, StoreError, read_rows
from ikbench.bench.run.worker_pool import IN_FLIGHT, WorkerPool
from ikbench.methods import parse_method_spec
from ikbench.problems import Status, build_suite, dump_problems, paper_problems

TIMING = list(TIMING_COLUMNS)

scaling_methods.register()


def paper_jobs(*specs: str) -> list[Job]:
    variants = [parse_method_spec(s) for s in specs]
    return [Job(p, v, "paper") for p in build_suite("paper") for v in variants]


def untimed(frame: pd.DataFrame) -> pd.DataFrame:
    """The non-timing columns that hold a value (parameters of absent methods dropped)."""
    return frame.drop(columns=TIMING).dropna(axis=1, how="all").reset_index(drop=True)


@pytest.fixture(scope="module")
def dask_address() -> Iterator[str]:
    with local_cluster(2) as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def sample_jobs() -> list[Job]:
    return paper_jobs("spring_zeta", "spring", "multiplier:alpha=0.5")


@pytest.fixture(scope="module")
def serial_frame(sample_jobs: list[Job]) -> pd.DataFrame:
    return results_frame(s.row for s in run_jobs(sample_jobs, quiet=True))


@pytest.mark.parametrize("slow_parent", [False, True])
def test_a_worker_death_blames_its_solve_not_the_jobs_waiting_in_its_pipe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, slow_parent: bool
) -> None:
    if slow_parent:  # the parent lags after each row: the worker dies before it looks again
        finished = WorkerPool._finished

        def lagging(self, worker, ready, now):
            outcome = finished(self, worker, ready, now)
            if outcome is not None and outcome[1]:
                time.sleep(0.05)
            return outcome

        monkeypatch.setattr(WorkerPool, "_finished", lagging)
    marks = tmp_path / "marks"
    marks.mkdir()
    variant = parse_method_spec(f"test_killed_once:marks={marks}")
    problems = build_suite("pose", count=4, robots=["panda"])  # one structure: one group
    killer = problems[1]
    for problem in problems:  # only the second problem's first solve kills its worker
        if problem is not killer:
            (marks / problem.id.replace("/", "_")).touch()
    jobs = [Job(p, variant, "pose") for p in problems]
    pool = WorkerPool(1)
    assert IN_FLIGHT >= 2  # so the third job waits in the pipe when the second one kills
    rows = {index: row for index, row, _ in pool.imap_unordered(jobs)}
    assert sorted(rows) == list(range(len(jobs)))
    died = "run again after its worker died (killed by signal SIGKILL)"
    for index, row in rows.items():
        assert row["status"] != "error", row["message"]
        assert (died in row["message"]) == (index == 1), (index, row["message"])


@pytest.mark.slow
@pytest.mark.parametrize("kills", ["once", "always"])
def test_a_death_inside_a_batch_blames_the_job_the_worker_was_at(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kills: str
) -> None:
    """Quick jobs go to a worker in batches; the killer sits in the middle of one, after
    jobs the worker had done but not sent: those run again unblamed, the killer is run
    again (and is an error row if it kills again), and nothing else is blamed."""
    monkeypatch.setattr(worker_pool, "BATCH_SECONDS", 1e6)  # batches as large as allowed
    sent: list[list[int]] = []
    send = WorkerPool._send

    def noted(worker, batch) -> None:
        sent.append([index for index, _ in batch])
        send(worker, batch)

    monkeypatch.setattr(WorkerPool, "_send", staticmethod(noted))
    problems = build_suite("pose", count=12, robots=["panda"])  # one structure: one group
    victim = 6
    if kills == "once":
        marks = tmp_path / "marks"
        marks.mkdir()
        for problem in problems:
            if problem is not problems[victim]:
                (marks / problem.id.replace("/", "_")).touch()
        variant = parse_method_spec(f"test_killed_once:marks={marks}")
    else:
        variant = parse_method_spec(f"test_kills_one:victim={problems[victim].id}")
    jobs = [Job(p, variant, "pose") for p in problems]
    rows = {index: row for index, row, _ in WorkerPool(1).imap_unordered(jobs)}
    assert sorted(rows) == list(range(len(jobs)))
    batch = next(b for b in sent if victim in b)
    assert batch.index(victim) > 0  # jobs before it in its batch were done, not sent
    for index, row in rows.items():
        if index == victim and kills == "always":
            assert row["status"] == "error" and "also when run again" in row["message"]
            continue
        assert row["status"] != "error", (index, row["message"])
        assert ("worker died" in row["message"]) == (index == victim), (index, row["message"])


@pytest.mark.slow
def test_forked_workers_get_indices_and_spawned_ones_the_jobs_with_the_same_rows(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from ikbench.bench.run.store import encode_row

    inherited: list[bool] = []
    start = WorkerPool._start_workers

    def noted(pool: WorkerPool, count: int) -> list:
        workers = start(pool, count)
        inherited.extend(worker.inherited for worker in workers)
        return workers

    monkeypatch.setattr(WorkerPool, "_start_workers", noted)

    def untimed(row: dict) -> dict:
        """The row's values as its store line holds them, timing columns left out."""
        return {k: v for k, v in json.loads(encode_row(row)).items() if k not in TIMING}

    problems = build_suite("pose", count=2, robots=["panda", "ur5"])
    methods = ("spring_zeta", "rtb_lm")
    jobs = [Job(p, parse_method_spec(m), "pose") for p in problems for m in methods]
    rows = {}
    for method in ("fork", "spawn"):
        pool = WorkerPool(2, start_method=method)
        rows[method] = {index: row for index, row, _ in pool.imap_unordered(jobs)}
        assert sorted(pool.encoded) == list(range(len(jobs)))  # each line made by its worker
        for index, row in rows[method].items():
            line = {k: v for k, v in json.loads(pool.encoded[index]).items() if k not in TIMING}
            assert line == untimed(row)
    assert inherited == [True, True, False, False]  # forked: the jobs; spawned: none
    assert {i: untimed(r) for i, r in rows["fork"].items()} == {
        i: untimed(r) for i, r in rows["spawn"].items()
    }


TIMING = set(TIMING_COLUMNS)


@pytest.mark.slow
@pytest.mark.distributed
def test_workers_and_dask_give_the_serial_rows(
    sample_jobs: list[Job], serial_frame: pd.DataFrame, dask_address: str
) -> None:
    assert dask_address.startswith("tcp://127.0.0.1:")
    for executor in (ProcessExecutor(2), DaskExecutor(dask_address)):
        frame = results_frame(s.row for s in run_jobs(sample_jobs, quiet=True, executor=executor))
        pd.testing.assert_frame_equal(untimed(frame), untimed(serial_frame))
        assert (frame["wall_time_s"] > 0).all()
        assert len(executor.harness_time_s) == len(sample_jobs)


@pytest.mark.slow
def test_a_solve_over_the_time_limit_becomes_a_timeout_row(serial_frame: pd.DataFrame) -> None:
    jobs = paper_jobs("spring_zeta", "test_hang")[:4]  # test1: sz, hang; test2: sz, hang
    executor = make_executor(time_limit_s=0.5)
    assert isinstance(executor, ProcessExecutor) and executor.workers == 1
    frame = results_frame(s.row for s in run_jobs(jobs, quiet=True, executor=executor))
    assert list(frame["status"])[1::2] == [Status.TIMEOUT] * 2
    assert frame["message"][1].startswith("time limit of 0.5 s exceeded")
    assert (frame["wall_time_s"][1::2] >= 0.5).all()
    reference = serial_frame[serial_frame["method"] == "spring_zeta"].head(2)
    pd.testing.assert_frame_equal(untimed(frame.iloc[0::2]), untimed(reference))


@pytest.mark.slow
def test_a_crashing_worker_becomes_an_error_row_and_the_run_goes_on(
    serial_frame: pd.DataFrame,
) -> None:
    jobs = paper_jobs("spring_zeta", "test_segfault", "test_exit")
    frame = results_frame(s.row for s in run_jobs(jobs, quiet=True, executor=ProcessExecutor(2)))
    by_method = {m: group for m, group in frame.groupby("method")}
    assert (by_method["test_segfault"]["status"] == Status.ERROR).all()
    assert by_method["test_segfault"]["message"].str.contains("SIGSEGV").all()
    assert by_method["test_exit"]["message"].str.contains("exit code 3").all()
    reference = serial_frame[serial_frame["method"] == "spring_zeta"]
    pd.testing.assert_frame_equal(untimed(by_method["spring_zeta"]), untimed(reference))


@pytest.mark.slow
@pytest.mark.distributed
def test_a_dask_worker_crash_becomes_an_error_row(dask_address: str) -> None:
    jobs = paper_jobs("test_segfault", "spring_zeta")[:4]
    frame = results_frame(
        s.row for s in run_jobs(jobs, quiet=True, executor=DaskExecutor(dask_address))
    )
    outcomes = list(zip(frame["status"], frame["message"], strict=True))
    assert list(frame["status"][0::2]) == [Status.ERROR] * 2, outcomes
    assert frame["message"][0].startswith("Dask worker died during the solve, also when run alone")
    assert (frame["status"][1::2] == Status.CONVERGED).all(), outcomes


@pytest.mark.slow
@pytest.mark.distributed
def test_a_local_cluster_keeps_its_workers_however_long_one_is_down() -> None:
    """Dask closes a worker's nanny for good when no worker of its name is back
    ``lost-worker-timeout`` after a removal: with a worker that dies again and again, the
    cluster lost its workers one by one (and the run stopped without any). The local
    cluster keeps them, whatever that setting says around it (without, this run stops
    after :data:`~ikbench.bench.run.executors.NO_WORKER_TIMEOUT_S`)."""
    import dask

    jobs = paper_jobs("test_segfault", "spring_zeta")[:2]
    with (
        dask.config.set({"distributed.deploy.lost-worker-timeout": "10ms"}),
        local_cluster(1) as cluster,
    ):
        executor = DaskExecutor(cluster.scheduler_address)
        frame = results_frame(s.row for s in run_jobs(jobs, quiet=True, executor=executor))
        assert len(cluster.workers) == 1
    assert list(frame["status"]) == [Status.ERROR, Status.CONVERGED], list(frame["message"])


ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), str(REPO)])}
STATE_TIMEOUT_S = 120.0  # only a broken run takes this long to reach a state


def _ikbench_run(*args: str) -> list[str]:
    """``ikbench run --quiet`` in a fresh interpreter."""
    return [sys.executable, "-m", "ikbench.bench.cli", "run", "--quiet", *args]


def _cli(*args: str) -> list[str]:
    """``ikbench run`` on the paper suite, with the test methods as a ``--plugin``."""
    return _ikbench_run("--suite", "paper", "--plugin", "scaling_methods", *args)


def _method_args(specs: list[str]) -> list[str]:
    return [arg for spec in specs for arg in ("--method", spec)]


def _wait_for_rows(process: subprocess.Popen, store: Path, rows: int) -> None:
    """Return once ``store`` holds ``rows`` whole rows (lines ended); fail if the run ends
    first."""
    deadline = time.monotonic() + STATE_TIMEOUT_S
    while not (store.is_file() and store.read_text().count("\n") >= rows):
        assert process.poll() is None, f"the run ended (code {process.returncode}) first"
        assert time.monotonic() < deadline, f"no {rows} rows in {store} after a long wait"
        time.sleep(0.02)


def _interrupt_after(command: list[str], rows: int, sig: int, out: Path) -> int:
    """Start ``command``, send ``sig`` once the store holds ``rows`` rows; its exit code.

    The run must contain gated solves (``test_gated``) with fewer tickets than it has gated
    jobs, so that it waits at the gate and cannot finish before the signal.
    """
    # Ctrl-C's default action in the child whatever this process's disposition (an ignored
    # SIGINT is inherited across exec, and Python then installs no KeyboardInterrupt)
    restore = functools.partial(signal.signal, signal.SIGINT, signal.SIG_DFL)
    process = subprocess.Popen(command, env=ENV, cwd=REPO, preexec_fn=restore)
    try:
        _wait_for_rows(process, out / STORE_NAME, rows)
        process.send_signal(sig)
        return process.wait(timeout=STATE_TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def _gated_specs(tmp_path: Path, tickets: int) -> tuple[list[str], Path]:
    """spring_zeta and a gated method whose gate (in ``tmp_path``) lets ``tickets``
    solves through before it is opened."""
    gate = scaling_methods.make_gate(tmp_path / "gate", tickets)
    return ["spring_zeta", f"test_gated:gate={gate}"], gate


# The paper's 5 problems x 2 methods, 2 gated solves let through: a serial run stores 5
# rows (spring_zeta on tests 1-3, the gated solve on tests 1-2) and waits; 2 workers 6.
PAPER_JOBS, TICKETS, ROWS_AT_GATE = 10, 2, 5


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "first", "second"),
    [(signal.SIGINT, ["--workers", "2"], []), (signal.SIGKILL, [], ["--workers", "2"])],
)
def test_an_interrupted_run_resumes_without_duplicates_or_gaps(
    tmp_path: Path, sig: int, first: list[str], second: list[str]
) -> None:
    out = tmp_path / "run"
    specs, gate = _gated_specs(tmp_path, TICKETS)
    methods = _method_args(specs)
    jobs = paper_jobs(*specs)
    assert len(jobs) == PAPER_JOBS
    code = _interrupt_after(_cli(*methods, "--out", str(out), *first), ROWS_AT_GATE, sig, out)
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    saved = read_rows(out / STORE_NAME)
    assert ROWS_AT_GATE <= len(saved) < len(jobs)
    if sig == signal.SIGINT:  # Ctrl-C also writes results.csv with every finished row
        assert len(pd.read_csv(out / "results.csv")) == len(saved)
    scaling_methods.open_gate(gate)
    resume = _cli(*methods, "--resume", str(out), *second)
    subprocess.run(resume, env=ENV, cwd=REPO, check=True, timeout=STATE_TIMEOUT_S)
    rows = read_rows(out / STORE_NAME)
    keys = [row_key(r) for r in rows]
    assert len(keys) == len(set(keys)) == len(jobs)
    # finished rows kept as they were, not redone (the reference pass then adds its columns)
    assert _solved(rows[: len(saved)]) == _solved(saved)
    frame = pd.read_csv(out / "results.csv")
    reference = pd.read_csv(_serial_csv(specs, tmp_path / "reference"))
    pd.testing.assert_frame_equal(untimed(frame), untimed(reference))
    meta = json.loads((out / "run.json").read_text())
    assert meta["resumed_solves"] == len(saved)


REFERENCE_COLUMN = re.compile(r"energy_(ref|gap|ref_source)_l\d+|negative_gap")


def _solved(rows: list[dict]) -> list[dict]:
    """The rows without the columns the reference pass fills."""
    return [{k: v for k, v in row.items() if not REFERENCE_COLUMN.fullmatch(k)} for row in rows]


def _serial_csv(specs: list[str], out: Path, *selection: str) -> Path:
    """results.csv of an uninterrupted serial run of the specs on the paper suite (or on
    ``selection``)."""
    chosen = list(selection) or ["--suite", "paper"]
    command = ["run", "--quiet", *chosen, *_method_args(specs), "--out", str(out)]
    assert main(command) == 0
    return out / "results.csv"


def _store_keys(out: Path) -> list:
    return [row_key(row) for row in read_rows(out / STORE_NAME)]


@pytest.mark.slow
def test_a_killed_run_resumes_its_own_selection_from_the_directory_alone(
    tmp_path: Path,
) -> None:
    out = tmp_path / "run"
    specs, gate = _gated_specs(tmp_path, TICKETS)
    selection = ["--suite", "paper", "--suite", "conflict", "--robot", "paper9", "--count", "2"]
    selection += ["--no-reference"]
    command = _ikbench_run(*selection, "--plugin", "scaling_methods", *_method_args(specs))
    code = _interrupt_after([*command, "--out", str(out)], ROWS_AT_GATE, signal.SIGKILL, out)
    assert code == -signal.SIGKILL and not (out / "run.json").exists()
    saved = read_rows(out / STORE_NAME)
    scaling_methods.open_gate(gate)
    resume = _ikbench_run("--resume", str(out), "--workers", "2")
    subprocess.run(resume, env=ENV, cwd=REPO, check=True, timeout=STATE_TIMEOUT_S)
    reference = pd.read_csv(_serial_csv(specs, tmp_path / "whole", *selection))
    keys, whole = _store_keys(out), _store_keys(tmp_path / "whole")
    assert len(keys) == len(set(keys)) == len(whole) == 14  # paper 5 + conflict 2, x 2
    assert set(keys) == set(whole)
    assert read_rows(out / STORE_NAME)[: len(saved)] == saved
    meta = json.loads((out / "run.json").read_text())
    assert (meta["resumed_solves"], meta["new_solves"]) == (len(saved), 14 - len(saved))
    frame = pd.read_csv(out / "results.csv")  # --no-reference kept, as every other option
    pd.testing.assert_frame_equal(untimed(frame), untimed(reference))


def _finished_paper_run(out: Path) -> list[str]:
    """A finished run of spring_zeta on the paper suite in ``out``; its options."""
    options = ["--suite", "paper", "--method", "spring_zeta", "--no-report", "--no-reference"]
    assert main(["run", "--quiet", *options, "--out", str(out)]) == 0
    return options


def _contents(out: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(out.iterdir())}


def test_resuming_a_finished_run_solves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    options = _finished_paper_run(tmp_path)
    record = json.loads((tmp_path / "selection.json").read_text())
    assert record["format"] == 1 and record["jobs"] == 5
    assert record["options"]["suite"] == ["paper"] and record["options"]["no_reference"]
    before = _contents(tmp_path)
    capsys.readouterr()
    assert main(["run", "--resume", str(tmp_path)]) == 0
    assert "complete: all 5 solves are stored" in capsys.readouterr().err
    assert main(["run", "--quiet", "--resume", str(tmp_path), *options[:4]]) == 0
    assert "nothing to solve" in capsys.readouterr().err
    assert _contents(tmp_path) == before


def test_a_resume_with_another_selection_is_refused_naming_the_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _finished_paper_run(tmp_path)
    before = _contents(tmp_path)
    capsys.readouterr()
    command = ["run", "--quiet", "--resume", str(tmp_path), "--suite", "pose"]
    assert main([*command, "--method", "spring", "--count", "2"]) == 2
    err = capsys.readouterr().err
    assert "the selection differs from the run's" in err
    assert "--suite pose (recorded: paper)" in err and "--count 2 (recorded: not given)" in err
    assert "--method spring (recorded: spring_zeta)" in err
    assert main(["run", "--quiet", "--resume", str(tmp_path), "--repeat", "2"]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "--repeat 2 (recorded: not given)" in err
    assert _contents(tmp_path) == before


def test_a_resume_refuses_a_problem_file_changed_since_the_run_started(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    problems = dump_problems(paper_problems()[:2], tmp_path / "problems.yaml")
    out = tmp_path / "run"
    command = ["run", "--quiet", "--problems", str(problems), "--method", "spring_zeta"]
    assert main([*command, "--no-report", "--out", str(out)]) == 0
    record = json.loads((out / "selection.json").read_text())
    assert record["problem_files"][0]["resolved"] == str(problems.resolve())
    dump_problems(paper_problems()[:3], problems)
    capsys.readouterr()
    assert main(["run", "--quiet", "--resume", str(out)]) == 2
    assert f"--problems {problems}: the file changed since the run started" in (
        capsys.readouterr().err
    )


def test_a_directory_without_a_record_resumes_from_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    options = _finished_paper_run(tmp_path)
    (tmp_path / "selection.json").unlink()
    capsys.readouterr()
    assert main(["run", "--quiet", "--resume", str(tmp_path), *options]) == 0
    assert "has no selection.json" in capsys.readouterr().err
    meta = json.loads((tmp_path / "run.json").read_text())
    assert (meta["resumed_solves"], meta["new_solves"]) == (5, 0)
    assert "selection_id" not in meta and not (tmp_path / "selection.json").exists()


class _CountingFile:
    """A store's file that counts the rows of each write."""

    def __init__(self, file) -> None:
        self.file, self.rows_per_write = file, []

    def write(self, data: bytes) -> int:
        self.rows_per_write.append(data.count(b"\n"))
        return self.file.write(data)

    def __getattr__(self, name: str):
        return getattr(self.file, name)


@pytest.mark.parametrize("workers", [1, 2])
def test_the_store_writes_the_rows_that_finish_together_at_once(
    tmp_path: Path, sample_jobs: list[Job], workers: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # batches as large as allowed, however long a solve takes on this machine
    monkeypatch.setattr(worker_pool, "BATCH_SECONDS", 1e6)
    executor = make_executor(workers=workers)
    try:
        with ResultStore(tmp_path) as store:
            store._file = counted = _CountingFile(store._file)
            solves = run_jobs(sample_jobs, quiet=True, executor=executor, store=store)
    finally:
        executor.close()
    writes = counted.rows_per_write
    assert sum(writes) == len(sample_jobs) == len(store.rows)
    assert len(writes) < len(sample_jobs)  # several rows a write: the groups, the messages
    assert all(s.encoded is not None for s in solves)  # each line made where it was solved
    assert sorted(map(row_key, store.rows)) == sorted(row_key(s.row) for s in solves)
    stored = [row_key(row) for row in read_rows(tmp_path / STORE_NAME)]
    assert stored == [row_key(row) for row in store.rows]


def test_store_ignores_a_truncated_last_line_and_refuses_a_missing_store(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="cannot resume"):
        ResultStore(tmp_path / "none", resume=True)
    with ResultStore(tmp_path) as store:
        store.append({"a": 1, "b": float("nan")})
        store.append({"a": 2, "c": "x"})
    path = tmp_path / STORE_NAME
    path.write_text(path.read_text() + '{"a": 3, "b"')
    store = ResultStore(tmp_path, resume=True)
    store.close()
    assert [r["a"] for r in store.rows] == [1, 2]
    assert math.isnan(store.rows[0]["b"]) and store.rows[1] == {"a": 2, "c": "x"}
    assert [r["a"] for r in read_rows(path)] == [1, 2]  # the truncated line was dropped
    path.write_text('{"a": 1\n{"a": 2}\n')
    with pytest.raises(StoreError, match=":1: not a JSON row"):
        read_rows(path)


def test_the_store_syncs_in_the_background_and_once_more_on_close(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading

    from ikbench.bench.run import store as store_module

    release, entered, synced = threading.Event(), threading.Event(), []

    def slow_fsync(descriptor: int) -> None:  # a disk that takes its time
        synced.append(threading.current_thread().name)
        if threading.current_thread() is not threading.main_thread():
            entered.set()
            assert release.wait(timeout=30)

    with ResultStore(tmp_path, sync_interval_s=0.0) as store:
        monkeypatch.setattr(store_module.os, "fsync", slow_fsync)
        try:
            store.append({"a": 1})  # returns while its fsync waits for the disk
            assert entered.wait(timeout=30)  # the thread may start late on a loaded machine
            store.append({"a": 2})  # none started: one is under way
            assert synced == ["ikbench-store-fsync"]
            assert [row["a"] for row in read_rows(tmp_path / STORE_NAME)] == [1, 2]  # flushed
        finally:
            release.set()
    assert synced == ["ikbench-store-fsync", "MainThread"]  # close waited, then synced


def test_a_failed_background_sync_is_raised_and_the_store_still_closes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ikbench.bench.run import store as store_module

    def failing_fsync(descriptor: int) -> None:
        raise OSError(5, "Input/output error")

    store = ResultStore(tmp_path, sync_interval_s=0.0)
    monkeypatch.setattr(store_module.os, "fsync", failing_fsync)
    store.append({"a": 1})
    with pytest.raises(OSError, match="Input/output error"):
        store.close()
    assert store._file.closed
    assert [row["a"] for row in read_rows(tmp_path / STORE_NAME)] == [1]


def test_the_store_gives_back_nan_infinities_and_numpy_values_as_the_row_held_them(
    tmp_path: Path,
) -> None:
    import numpy as np

    row = {
        "problem_id": "p/0",
        "message": "Infinity",  # a text column keeps its text
        "verified": np.bool_(True),
        "iterations": np.int64(7),
        "wall_time_s": np.float64(1e-5),
        "energy_l0": math.nan,
        "energy_l1": math.inf,
        "energy_gap_l0": -math.inf,
        "tags": ("pose", "panda"),
        "stop_levels": (0, 1),
        "q0_rad": np.array([0.0, -1.5708, 1e-300]),
        "q_final_rad": np.array([math.nan, math.inf, -math.inf, 0.1]),
        "trace_energy_l0": np.array([2.0, 1.0])[::-1],  # not contiguous: the fallback
        "environment": {"numpy": "2.4.6"},
    }
    with ResultStore(tmp_path) as store:
        store.append(row)
    (back,) = ResultStore(tmp_path, resume=True).rows
    assert set(back) == set(row)
    for name, value in row.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(back[name], value)  # NaN where NaN, each infinity
        elif isinstance(value, float) and math.isnan(value):
            assert isinstance(back[name], float) and math.isnan(back[name])
        else:
            assert back[name] == value
    assert back["energy_l1"] == math.inf and back["energy_gap_l0"] == -math.inf
    assert json.loads((tmp_path / STORE_NAME).read_text())["energy_l0"] is None


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("energy_l1", math.inf),  # a declared float
        ("iterations", -math.inf),  # a declared int holding a float
        ("param_tol", math.inf),  # a parameter
        ("info_extra", -math.inf),  # an undeclared column
        ("q_final_rad", [0.1, math.inf]),  # a declared vector
        ("q_final_rad", math.inf),  # a declared vector holding a scalar
        ("q_final_rad", [[0.0, -math.inf]]),  # ... a 2-D array
        ("info_extra", [math.nan, -math.inf]),  # an undeclared array
        ("q0_rad", [*range(70), math.inf]),  # a long vector
    ],
)
def test_an_infinity_alone_in_any_column_is_read_back(
    tmp_path: Path, name: str, value: object
) -> None:
    import numpy as np

    row = {
        "problem_id": "p/0",
        "energy_l1": 1.0,
        "iterations": 3,
        "param_tol": 1e-3,
        "info_extra": 0.5,
        "q0_rad": np.zeros(3),
        "q_final_rad": np.ones(2),
        "message": "",
    }
    with ResultStore(tmp_path) as store:
        store.append(row)  # the same columns without an infinity first
        row[name] = np.array(value) if isinstance(value, list) else value
        store.append(row)
    clean, back = ResultStore(tmp_path, resume=True).rows
    if isinstance(value, float) and name != "q_final_rad":  # a scalar column: a float again
        assert isinstance(back[name], float) and back[name] == value, back[name]
    np.testing.assert_array_equal(np.asarray(back[name], dtype=float).ravel(), np.ravel(value))
    assert all(np.all(np.isfinite(np.asarray(v))) for v in clean.values() if not isinstance(v, str))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"workers": 0}, "--workers must be >= 1"),
        ({"time_limit_s": -1.0}, "--time-limit must be a positive"),
        ({"dask": "local", "time_limit_s": 1.0}, "not supported with --dask"),
    ],
)
def test_bad_executor_options_are_refused(options: dict, message: str) -> None:
    with pytest.raises(ExecutorError, match=message):
        make_executor(**options)


@pytest.mark.slow
def test_cli_reports_bad_options_and_records_the_executor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "--quiet", "--suite", "paper", "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    assert main(["run", "--quiet", "--suite", "paper", "--resume", str(tmp_path / "x")]) == 2
    assert "cannot resume" in capsys.readouterr().err
    args = ["run", "--quiet", "--suite", "paper", "--method", "spring_zeta", "--workers", "3"]
    args += ["--out", str(tmp_path)]
    assert main(args) == 0
    meta = json.loads((tmp_path / "run.json").read_text())
    assert (meta["executor"], meta["workers"]) == ("processes", 3)
    if (os.cpu_count() or 1) < 3:
        assert "3 workers on" in meta["timing_warning"]
        assert "warning: 3 workers on" in capsys.readouterr().err
    assert isinstance(make_executor(), SerialExecutor)


def test_harness_overhead_is_measured_around_each_solve() -> None:
    jobs = paper_jobs("spring_zeta", "test_slow:delay=0.02")[:4]
    figure = measure_overhead(jobs, SerialExecutor())
    assert figure.solves == 4 and figure.method_s >= 2 * 0.02
    assert figure.harness_s >= figure.method_s and figure.elapsed_s >= figure.harness_s
    assert "serial" in format_overhead_table([figure])
    own = figure.harness_s - figure.method_s - figure.prepare_s
    assert figure.harness_share == pytest.approx(own / figure.method_s)
    assert figure.harness_per_solve_s * figure.solves == pytest.approx(own)
    header, line = format_overhead_table([figure]).splitlines()
    share = line.split()[header.split().index("harness_%_of_method")]
    assert float(share) == pytest.approx(100 * figure.harness_share, abs=1e-3)
    idle = dataclasses.replace(figure, method_s=0.0)
    assert math.isnan(idle.harness_share)


def test_the_independent_split_keeps_groups_whole_and_balances_their_times() -> None:
    problems = build_suite("pose", 6, robots=["panda", "ur5"])
    variants = [parse_method_spec(m) for m in ("spring_zeta", "dls_nullspace", "multiplier")]
    jobs = [Job(p, v, "pose") for p in problems for v in variants]
    seconds = [0.01 if job.variant.name == "multiplier" else 0.001 for job in jobs]
    parts = split_by_solver(jobs, seconds, 2)
    assert sorted(i for part in parts for i in part) == list(range(len(jobs)))
    for part in parts:  # no group is cut
        keys = {solver_key(jobs[i]) for i in part}
        assert all(solver_key(job) not in keys for i, job in enumerate(jobs) if i not in part)
    loads = sorted(sum(seconds[i] for i in part) for part in parts)
    assert loads == pytest.approx([0.072, 0.072])  # one slow group and two quick, each


@pytest.mark.slow
def test_independent_processes_solve_every_job_once() -> None:
    from ikbench.bench.cli.overhead import independent_figure, serial_figure

    jobs = paper_jobs("spring_zeta", "dls_nullspace")[:6]
    serial = serial_figure(jobs, quiet=True, description="serial")
    assert len(serial.job_seconds) == len(jobs) and min(serial.job_seconds) > 0
    figure = independent_figure(jobs, 2, serial.job_seconds)
    assert figure is not None and figure.executor == "independent" and figure.workers == 2
    assert figure.solves == len(jobs) and len(figure.ratios) == len(jobs)
    assert 0 < figure.method_s <= figure.harness_s and figure.elapsed_s > 0


def test_speed_report_skips_unregistered_methods_with_a_note() -> None:
    variants, notes = available_variants(["spring_zeta", "no_such_method"])
    assert [v.name for v in variants] == ["spring_zeta"]
    assert notes == ["no_such_method: method not registered; skipped"]


@pytest.mark.parametrize("n_jobs, workers", [(0, 2), (1, 2), (15, 2), (100, 2), (5000, 64)])
def test_dask_chunks_cover_every_job_once_and_keep_the_workers_busy(n_jobs, workers) -> None:
    sizes = chunk_sizes(n_jobs, workers)
    assert sum(sizes) == n_jobs and all(0 < size <= CHUNK_JOBS for size in sizes)
    if n_jobs >= workers * TASKS_PER_WORKER:
        assert len(sizes) >= workers * TASKS_PER_WORKER


@pytest.mark.slow
@pytest.mark.distributed
def test_dask_rows_sent_in_chunks_are_the_serial_rows(
    sample_jobs: list[Job], serial_frame: pd.DataFrame, dask_address: str, monkeypatch
) -> None:
    monkeypatch.setattr(executors, "TASKS_PER_WORKER", 1)  # chunks of several solves
    assert max(chunk_sizes(len(sample_jobs), 2)) > 1
    executor = DaskExecutor(dask_address)
    frame = results_frame(s.row for s in run_jobs(sample_jobs, quiet=True, executor=executor))
    pd.testing.assert_frame_equal(untimed(frame), untimed(serial_frame))
