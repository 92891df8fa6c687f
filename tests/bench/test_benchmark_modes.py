"""The two modes of tests/benchmarks: plain pytest runs each solve once; timing runs rounds.

A plugin method (given with ``--ikbench-plugin``) counts its solves in a file, so the
number of solves each mode performs is observed, not assumed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from _paths import REPO
from _plugin_sources import COUNTING, write_plugin

from ikbench.bench.measure.benchmarks import paper_tests
from ikbench.bench.measure.from_benchmark import BenchmarkJsonError, convert

ROOT = REPO
SELECT = "plugin_counting and paper/test"


def _pytest(tmp_path: Path, plugin: Path, *args: str) -> tuple[subprocess.CompletedProcess, list]:
    count_file = tmp_path / f"count-{len(list(tmp_path.iterdir()))}.txt"
    # a pytest of its own: not this run's plugins, nor its xdist worker's identity (with
    # PYTEST_XDIST_WORKER set, pytest-benchmark takes itself for an xdist worker and refuses
    # --benchmark-only)
    env = {
        k: v
        for k, v in os.environ.items()
        if k != "IKBENCH_PLUGINS" and not k.startswith(("PYTEST_XDIST", "PYTEST_CURRENT"))
    }
    env["COUNT_FILE"] = str(count_file)
    command = [sys.executable, "-m", "pytest", "tests/benchmarks/test_solve_benchmarks.py"]
    command += ["-q", "-p", "no:cacheprovider", "-k", SELECT, "--ikbench-plugin", str(plugin)]
    done = subprocess.run(
        [*command, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    solves = count_file.read_text().split() if count_file.exists() else []
    return done, solves


@pytest.fixture(scope="module")
def counting_plugin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_plugin(tmp_path_factory.mktemp("counting"), "counting", COUNTING)


@pytest.mark.slow
def test_plain_pytest_executes_each_benchmark_once(tmp_path, counting_plugin) -> None:
    done, solves = _pytest(tmp_path, counting_plugin)
    assert done.returncode == 0, done.stdout + done.stderr
    assert sorted(solves) == sorted(p.id for p in paper_tests())  # one solve per benchmark


@pytest.mark.slow
def test_timing_mode_runs_rounds_and_saves_convergence(tmp_path, counting_plugin) -> None:
    saved = tmp_path / "bench.json"
    done, solves = _pytest(
        tmp_path,
        counting_plugin,
        "--benchmark-only",
        "--ikbench-rounds",
        "2",
        f"--benchmark-json={saved}",
    )
    assert done.returncode == 0, done.stdout + done.stderr
    ids = sorted(p.id for p in paper_tests())
    assert sorted(solves) == sorted(ids * 3)  # one warm-up round + two timed rounds each
    benchmarks = json.loads(saved.read_text())["benchmarks"]
    assert sorted(b["extra_info"]["problem_id"] for b in benchmarks) == ids
    for entry in benchmarks:
        info = entry["extra_info"]
        assert entry["group"] == "paper" and entry["stats"]["rounds"] == 2
        assert info["method"] == "plugin_counting" and info["status"] == "converged"
        assert info["verified"] is True and info["iterations"] > 0
        assert info["level_errors"][0]["energy"] < 0.1
    out = tmp_path / "report"
    frame_path = convert(saved, out)
    frame = pd.read_csv(frame_path)
    by_id = {b["extra_info"]["problem_id"]: b for b in benchmarks}
    for _, row in frame.iterrows():
        stats = by_id[row["problem_id"]]["stats"]
        assert row["wall_time_s"] == pytest.approx(stats["median"])
        assert row["time_per_iter_s"] == pytest.approx(stats["median"] / row["iterations"])
        assert row["bench_min_s"] == pytest.approx(stats["min"])
    assert json.loads((out / "run.json").read_text())["source"] == "pytest-benchmark"


def test_a_json_without_ikbench_rows_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"benchmarks": [{"name": "x", "stats": {}, "extra_info": {}}]}))
    with pytest.raises(BenchmarkJsonError, match="no ikbench benchmark"):
        convert(path, tmp_path / "out")
    path.write_text("[1, 2]")
    with pytest.raises(BenchmarkJsonError, match="no 'benchmarks' list"):
        convert(path, tmp_path / "out")


@pytest.mark.slow
def test_a_bad_pytest_plugin_is_a_usage_error_naming_it(tmp_path: Path) -> None:
    missing = tmp_path / "missing_plugin.py"
    command = [sys.executable, "-m", "pytest", "--co", "-q", "-p", "no:cacheprovider"]
    done = subprocess.run(
        [*command, "--ikbench-plugin", str(missing), "tests/benchmarks"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == pytest.ExitCode.USAGE_ERROR
    assert f"plugin file {str(missing)!r} failed to import: no such file" in done.stderr
