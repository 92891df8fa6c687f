"""What users bring and what goes wrong: bad arguments and files refused up front with one
line, no row vanishing from a report, failed steps as exit codes, run metadata and caches
independent of the working directory, and workers that die or outlive their parent."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import scaling_methods
from _paths import REPO, TESTS_DIR

from ikbench.bench.cli import main
from ikbench.bench.report.summary import summary_table
from ikbench.bench.results import read_results
from ikbench.bench.run import metadata
from ikbench.bench.run.plan import Selection
from ikbench.bench.run.store import STORE_NAME, read_rows
from ikbench.problems import dump_problems, paper_problems
from ikbench.problems.reference_cache import cache_dir

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), str(REPO)])}
RUN = [sys.executable, "-m", "ikbench.bench.cli", "run", "--quiet", "--no-reference"]
scaling_methods.register()


def _paper_file(path: Path, **changes: object) -> Path:
    """The paper's problems, changed, as a problem file."""
    return dump_problems([dataclasses.replace(p, **changes) for p in paper_problems()], path)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--count", "-1"], "--count must be a positive number of problems, got -1"),
        (["--suite", "reachable", "--count", "0"], "--count must be a positive number"),
        (["--suite", "paper", "--count", "3"], "'paper' is fixed"),
        (["--suite", "paper", "--out", "/proc/ikbench"], "--out /proc/ikbench: cannot write"),
        (["--suite", "paper", "--method", "nope"], "unknown method 'nope'"),
        (["--suite", "paper", "--retry-errors"], "--retry-errors needs --resume"),
        (["--suite", "paper", "--budget-ms", "inf"], "--budget-ms must be a positive, finite"),
        (["--suite", "paper", "--time-limit", "inf"], "--time-limit must be a positive, finite"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2_before_any_work(
    arguments, message, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(Selection, "problems", _never)
    args = ["run", "--quiet", "--no-reference", "--out", str(tmp_path / "out"), *arguments]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def _never(*args, **kwargs):
    raise AssertionError("a bad argument was noticed only after the problems were built")


def test_a_binary_problem_file_and_a_file_given_twice_are_refused(tmp_path, capsys):
    binary = tmp_path / "problems.yaml"
    binary.write_bytes(b"\xff\xfe\x00binary")
    assert main(["run", "--problems", str(binary), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(binary) in err and "not a text file in UTF-8" in err
    paper = _paper_file(tmp_path / "paper.yaml")
    twice = ["run", "--problems", str(paper), "--problems", str(tmp_path / "." / "paper.yaml")]
    assert main([*twice, "--out", str(tmp_path / "o")]) == 2
    assert "problem file given twice" in capsys.readouterr().err


def test_files_sharing_a_name_get_distinct_suite_labels(tmp_path):
    first = _paper_file(tmp_path / "a" / "set.yaml")
    second = _paper_file(tmp_path / "b" / "set.yaml", max_iter=999)
    args = ["run", "--quiet", "--no-report", "--no-reference", "--method", "spring_zeta"]
    args += ["--problems", str(first), "--problems", str(second), "--out", str(tmp_path / "o")]
    assert main(args) == 0
    suites = read_results(tmp_path / "o" / "results.csv")["suite"]
    assert sorted(set(suites)) == sorted({f"file:{first}", f"file:{second}"})


@pytest.mark.slow
def test_problems_without_a_family_stay_in_summary_and_page(tmp_path):
    mixed = [
        *paper_problems()[:2],
        *(dataclasses.replace(p, family="") for p in paper_problems()[2:]),
    ]
    path = dump_problems(mixed, tmp_path / "mixed.yaml")
    args = ["run", "--quiet", "--no-reference", "--problems", str(path), "--out", str(tmp_path)]
    assert main([*args, "--method", "spring_zeta"]) == 0
    summary = summary_table(read_results(tmp_path / "results.csv"))
    assert summary["solves"].sum() == len(mixed)
    html = (tmp_path / "report.html").read_text()
    assert "Family: paper" in html and "Family: (no family)" in html
    start = html.index('id="verdict"')
    verdict = html[start : html.index("</section>", start)]
    assert re.search(r"<td[^>]*>\(no family\)</td>", verdict)  # its table names them too


def test_a_failed_report_is_a_non_zero_exit_and_keeps_the_results(tmp_path, monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError("deliberately broken report")

    monkeypatch.setattr("ikbench.bench.run.pipeline.rebuild_report", broken)
    args = ["run", "--quiet", "--no-reference", "--suite", "paper", "--method", "spring_zeta"]
    assert main([*args, "--out", str(tmp_path)]) == 1
    assert "the report failed; results.csv is kept" in capsys.readouterr().err
    assert len(read_results(tmp_path / "results.csv")) == len(paper_problems())


def test_table2_says_not_run_for_methods_that_were_not_run(tmp_path, capsys):
    args = ["run", "--no-reference", "--no-report", "--suite", "paper", "--method", "spring_zeta"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    table = out.split("Table 2")[1].split("\n", 1)[1].split("\n\n")[0]  # the table's lines
    assert "not run" in table and "n/c" not in table and "Empty DataFrame" not in out


def test_run_json_records_ikbench_and_its_own_commit_from_another_repository(tmp_path, monkeypatch):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    monkeypatch.chdir(tmp_path)
    meta = metadata.run_metadata()
    assert meta["ikbench_version"] == metadata._version("ikbench")
    own = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    assert meta["commit"].split("+")[0] == own  # not tmp_path's (commit-less) repository


def test_the_reference_cache_follows_the_user_cache_directory(tmp_path, monkeypatch):
    monkeypatch.delenv("IKBENCH_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.chdir(tmp_path / "..")
    assert cache_dir() == tmp_path / "xdg" / "ikbench" / "references"
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine" / "references"


@pytest.mark.slow
def test_a_worker_killed_from_outside_is_replaced_and_its_solve_run_again(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    method = f"test_killed_once:marks={marks}"
    command = [*RUN, "--plugin", "scaling_methods", "--suite", "paper", "--method", method]
    subprocess.run([*command, "--workers", "2", "--out", str(tmp_path / "o")], env=ENV, check=True)
    rows = read_results(tmp_path / "o" / "results.csv")
    assert (rows["status"] != "error").all() and rows["verified"][:4].all()
    assert (
        rows["message"]
        .str.contains(r"run again after its worker died \(killed by signal SIGKILL\)")
        .all()
    )


@pytest.mark.slow
def test_resume_with_retry_errors_runs_the_error_rows_again(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    command = [*RUN, "--plugin", "scaling_methods", "--suite", "paper"]
    command += ["--method", f"test_fails_once:marks={marks}", "--method", "spring_zeta"]
    subprocess.run([*command, "--out", str(tmp_path)], env=ENV, check=True)
    first = read_results(tmp_path / "results.csv")
    assert (first.loc[first["method"] == "test_fails_once", "status"] == "error").all()
    subprocess.run([*command, "--resume", str(tmp_path), "--retry-errors"], env=ENV, check=True)
    again = read_results(tmp_path / "results.csv")
    assert len(again) == len(first) and (again["status"] != "error").all()
    assert len(read_rows(tmp_path / STORE_NAME)) == len(first)  # no duplicate rows


@pytest.mark.slow
def test_workers_exit_when_their_parent_is_killed(tmp_path):
    command = [*RUN, "--plugin", "scaling_methods", "--suite", "paper", "--workers", "2"]
    command += ["--method", "test_hang", "--out", str(tmp_path)]
    parent = subprocess.Popen(command, env=ENV)
    try:
        workers = _wait_for_children(parent, 2)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=WAIT_S)
    finally:
        if parent.poll() is None:
            parent.kill()
    _, alive = psutil.wait_procs(workers, timeout=WAIT_S)  # each exits within 0.5 s unloaded
    assert not alive, f"workers outlived their parent: {alive}"


WAIT_S = 60.0  # only a broken run takes this long to reach a state


def _wait_for_children(parent: subprocess.Popen, count: int) -> list[psutil.Process]:
    """``parent``'s worker processes once it has ``count`` (its solves hang: it keeps
    them); fail if it ends first."""
    deadline = time.monotonic() + WAIT_S
    while len(children := psutil.Process(parent.pid).children()) < count:
        assert parent.poll() is None, f"the run ended (code {parent.returncode}) first"
        assert time.monotonic() < deadline, f"no {count} workers after {WAIT_S} s"
        time.sleep(0.05)
    return children


@pytest.mark.slow
def test_a_serial_solve_that_exits_the_process_keeps_every_finished_row(tmp_path):
    command = [*RUN, "--plugin", "scaling_methods", "--suite", "paper"]
    command += ["--method", "spring_zeta", "--method", "test_exit", "--out", str(tmp_path)]
    ran = subprocess.run(command, env=ENV, capture_output=True)
    assert ran.returncode == 3  # os._exit(3) in the method ended ikbench itself
    rows = read_rows(tmp_path / STORE_NAME)
    # a serial run goes method variant by structure (grouped order): spring_zeta's group
    # of the paper robot ran, and each of its rows is kept; the crash kept none of its own
    solved = [(r["problem_id"], r["method"]) for r in rows]
    assert ("paper/test1", "spring_zeta") in solved and len(set(solved)) == len(solved)
    assert {method for _, method in solved} == {"spring_zeta"}
    statuses = {row["problem_id"]: json.loads(json.dumps(row))["status"] for row in rows}
    assert statuses["paper/test1"] == "converged" and "error" not in statuses.values()
