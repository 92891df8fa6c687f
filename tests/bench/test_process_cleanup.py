"""No process ikbench starts outlives it: for each pool (solve workers, the reference pass,
the report's renderers, ``--dask local``), ``ikbench`` is started as a subprocess, the test
waits until the pool's processes exist and work, records every descendant, signals the
``ikbench`` process and requires every descendant to be gone within 2 s."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import psutil
import pytest
from _paths import REPO, TESTS_DIR

from ikbench.bench.run.store import STORE_NAME, read_rows

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

GONE_WITHIN_S = 2.0  # the requirement, from the signal to the last descendant's end
REACH_TIMEOUT_S = 120.0  # for the phase to begin on a loaded, shared machine
POLL_S = 0.02
# a seed of no default suite: the references are not shipped, the pass solves them
REFERENCE_RUN = ["--suite", "unreachable", "--robot", "panda", "--count", "4", "--seed", "8"]
REFERENCE_RUN += ["--method", "spring_zeta", "--workers", "2"]


def _ikbench(*args: str) -> list[str]:
    return [sys.executable, "-m", "ikbench.bench.cli", *args]


def _env(cache: Path) -> dict[str, str]:
    """The test methods importable, and a reference cache of the test's own."""
    paths = os.pathsep.join([str(TESTS_DIR), str(REPO)])
    return {**os.environ, "PYTHONPATH": paths, "IKBENCH_CACHE": str(cache)}


def _start(command: list[str], env: dict[str, str], logs: Path) -> subprocess.Popen:
    """``command`` in the background, its output into files (a full pipe would block it)."""
    logs.mkdir(parents=True, exist_ok=True)
    out, err = (logs / "stdout").open("w"), (logs / "stderr").open("w")
    return subprocess.Popen(command, env=env, cwd=REPO, stdout=out, stderr=err)


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _wait_for(process: subprocess.Popen, reached: Callable[[], bool], what: str) -> None:
    """Poll until ``reached()``; fail if ``process`` ends first or it takes unreasonably long."""
    deadline = time.monotonic() + REACH_TIMEOUT_S
    while not reached():
        if process.poll() is not None:
            pytest.fail(f"ikbench ended (status {process.returncode}) before {what}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"no {what} after {REACH_TIMEOUT_S:.0f} s")
        time.sleep(POLL_S)


def _alive(process: psutil.Process) -> bool:
    """Still running (a zombie has ended: only its exit status waits to be read)."""
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _ends_its_tree(process: subprocess.Popen, sig: int, least: int) -> float:
    """Signal ``process``; seconds until each of its descendants (at least ``least`` of
    them, recorded just before) has ended. Fails past :data:`GONE_WITHIN_S`."""
    tree = _descendants(process.pid)
    assert len(tree) >= least, f"expected at least {least} descendants, found {tree}"
    start = time.monotonic()
    process.send_signal(sig)
    alive = tree
    while alive and time.monotonic() - start <= GONE_WITHIN_S:
        time.sleep(0.01)
        alive = [p for p in alive if _alive(p)]
    elapsed = time.monotonic() - start
    for leftover in alive:
        leftover.kill()
    process.wait(timeout=60)
    assert not alive, f"{alive} still alive {elapsed:.2f} s after {signal.Signals(sig).name}"
    print(f"{len(tree)} descendants gone {elapsed:.3f} s after {signal.Signals(sig).name}")
    return elapsed


@pytest.fixture(scope="module")
def solved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run of the reference selection without its reference pass."""
    out = tmp_path_factory.mktemp("solved")
    command = _ikbench("run", "--quiet", "--no-reference", *REFERENCE_RUN, "--out", str(out))
    env = _env(tmp_path_factory.mktemp("cache"))
    subprocess.run(command, env=env, cwd=REPO, check=True, timeout=300)
    return out


def _resume_references(solved: Path, tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A resume of ``solved`` (a copy) that asks for the references it was run without, with
    an empty reference cache: no solve is left, so its only child processes are the
    reference pass's; started once they exist."""
    out = tmp_path / "run"
    shutil.copytree(solved, out)
    command = _ikbench("run", "--quiet", "--no-report", *REFERENCE_RUN, "--reference")
    command += ["--resume", str(out)]
    process = _start(command, _env(tmp_path / "cache"), tmp_path / "logs")
    _wait_for(process, lambda: len(_descendants(process.pid)) >= 2, "reference workers")
    return process, out


def _marked_hang(tmp_path: Path, *executor: str) -> tuple[subprocess.Popen, Path]:
    """``ikbench run`` of a method that marks each solve it begins, then hangs."""
    marks = tmp_path / "marks"
    marks.mkdir()
    command = _ikbench("run", "--quiet", "--no-reference", "--plugin", "scaling_methods")
    command += ["--suite", "paper", "--method", f"test_marked_hang:marks={marks}", *executor]
    process = _start([*command, "--out", str(tmp_path / "out")], _env(tmp_path), tmp_path / "l")
    return process, marks


@pytest.mark.slow
def test_solve_workers_end_with_a_killed_run(tmp_path: Path) -> None:
    process, marks = _marked_hang(tmp_path, "--workers", "2")
    _wait_for(process, lambda: len(list(marks.iterdir())) >= 2, "two solves running")
    _ends_its_tree(process, signal.SIGKILL, least=2)


@pytest.mark.slow
@pytest.mark.distributed
def test_dask_local_workers_end_with_a_killed_run(tmp_path: Path) -> None:
    process, marks = _marked_hang(tmp_path, "--dask", "local", "--workers", "2")
    _wait_for(process, lambda: len(list(marks.iterdir())) >= 2, "two Dask solves running")
    _ends_its_tree(process, signal.SIGKILL, least=2)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_reference_workers_end_with_the_run(solved_run: Path, tmp_path: Path, sig: int) -> None:
    rows = read_rows(solved_run / STORE_NAME)
    process, out = _resume_references(solved_run, tmp_path)
    _ends_its_tree(process, sig, least=2)
    assert read_rows(out / STORE_NAME) == rows  # the stored solves are kept
    if sig == signal.SIGTERM:
        assert process.returncode == 130
        assert "interrupted in the reference pass" in (tmp_path / "logs/stderr").read_text()


@pytest.mark.slow
def test_report_renderers_end_with_a_killed_report(solved_run: Path, tmp_path: Path) -> None:
    command = _ikbench("report", str(solved_run / "results.csv"), "--workers", "2")
    process = _start([*command, "--out", str(tmp_path)], _env(tmp_path), tmp_path / "logs")
    _wait_for(process, lambda: len(_descendants(process.pid)) >= 2, "report renderers")
    _ends_its_tree(process, signal.SIGKILL, least=2)
