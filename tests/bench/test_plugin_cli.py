"""``ikbench run/list --plugin FILE`` end to end: bad solves become rows, the run goes on."""

from __future__ import annotations

from pathlib import Path

import pytest
from _plugin_sources import MISBEHAVING, sandbox_registry, write_plugin

from ikbench.bench.cli import main
from ikbench.bench.results import read_results
from ikbench.problems import paper_problems

__all__ = ("sandbox_registry",)

pytestmark = pytest.mark.usefixtures("sandbox_registry")


@pytest.fixture
def plugin_file(tmp_path: Path) -> Path:
    return write_plugin(tmp_path, "misbehaving", MISBEHAVING)


def test_run_records_every_failure_of_a_plugin_and_goes_on(tmp_path, plugin_file) -> None:
    methods = ["plugin_raises", "plugin_wrong_size", "plugin_not_finite", "plugin_not_a_result"]
    args = ["run", "--suite", "paper", "--plugin", str(plugin_file), "--out", str(tmp_path)]
    for method in [*methods, "plugin_fine:gain=2.0"]:
        args += ["--method", method]
    assert main([*args, "--quiet", "--no-report"]) == 0
    frame = read_results(tmp_path / "results.csv")
    assert len(frame) == len(paper_problems()) * (len(methods) + 1)
    by_method = {name: group for name, group in frame.groupby("method")}
    where = f"(plugin file {str(plugin_file.resolve())!r})"
    expected = {
        "plugin_raises": ("error", "raised RuntimeError: deliberate failure in plugin solve"),
        "plugin_wrong_size": ("error", "returned q of shape (11,), expected (9,)"),
        "plugin_not_finite": ("diverged", "returned a non-finite q (9 of 9 entries)"),
        "plugin_not_a_result": ("error", "returned ndarray, not a Result"),
    }
    for name, (status, text) in expected.items():
        rows = by_method[name]
        assert set(rows["status"]) == {status}, name
        for message in rows["message"]:
            assert text in message and where in message and f"method {name!r}" in message
    fine = by_method["plugin_fine"]  # the run went on: the good plugin method solved
    tests = fine[fine["problem_id"] != "paper/singular"]
    assert (tests["status"] == "converged").all() and tests["verified"].all()
    assert set(fine["param_gain"]) == {2.0}
    assert set(fine["non_default_params"]) == {("gain",)}


def test_list_shows_plugin_methods_with_their_origin(plugin_file, capsys) -> None:
    assert main(["list", "--plugin", str(plugin_file)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("  plugin_fine:"))
    assert line.endswith(f"  [plugin file {str(plugin_file.resolve())!r}]"), line
    assert "      gain = 1.0" in out


@pytest.mark.parametrize(
    ("source", "fragment"),
    [
        ("import not_a_module_anywhere_xyz\n", "failed to import: ModuleNotFoundError"),
        (
            "class Dup:\n    name = 'spring'\n    parameters = {}\n    def solve(self, p): ...\n",
            "method name 'spring' already exists",
        ),
        ("class Half:\n    name = 'half'\n    parameters = {}\n    solve = 3\n", "no solve"),
    ],
)
def test_a_bad_plugin_stops_the_cli_with_a_message_naming_it(
    tmp_path, capsys, source, fragment
) -> None:
    path = write_plugin(tmp_path, "bad", source)
    code = main(["run", "--plugin", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("ikbench: error: plugin file") and str(path.resolve()) in err
    assert fragment in err
    assert not (tmp_path / "out" / "results.csv").exists()


def test_overhead_measures_a_plugin_method_on_a_problem_file(
    tmp_path: Path, plugin_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ikbench.problems import build_suite, dump_problems

    problems = dump_problems(build_suite("pose", 2, robots=["ur5"]), tmp_path / "mine.yaml")
    args = ["overhead", "--problems", str(problems), "--plugin", str(plugin_file)]
    args += ["--method", "plugin_fine", "--method", "plugin_raises", "--repeat", "1"]
    assert main([*args, "--workers", "2", "--quiet"]) == 0
    header, *lines = capsys.readouterr().out.splitlines()[:4]
    solves = header.split().index("solves")
    executors = [line.split()[0] for line in lines]
    assert executors == ["serial", "processes", "independent"]
    assert all(int(line.split()[solves]) == 2 * 2 for line in lines)  # only the file's


def test_overhead_refuses_an_unknown_method_without_its_plugin(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["overhead", "--method", "plugin_fine", "--repeat", "1", "--quiet"]) == 2
    assert "plugin_fine" in capsys.readouterr().err


ODD_RESULTS = """
import numpy as np

from ikbench.problems import Result


def _result(problem, **fields):
    result = Result(q=np.asarray(problem.q0, dtype=float), status="max_iter", iterations=2)
    for name, value in fields.items():
        setattr(result, name, value)
    return result


class OddStatus:
    name = "plugin_odd_status"
    parameters = {}

    def solve(self, problem):
        return _result(problem, status="weird")


class NumberMessage:
    name = "plugin_number_message"
    parameters = {}

    def solve(self, problem):
        return _result(problem, message=12345)


class FlatTrace:
    name = "plugin_flat_trace"
    parameters = {}

    def solve(self, problem):
        return _result(problem, level_energy_trace=np.ones(5))


class ListTrace:
    name = "plugin_list_trace"
    parameters = {}

    def solve(self, problem):
        return _result(problem, level_energy_trace=[[1.0] * problem.n_levels] * 3)


IKBENCH_METHODS = [OddStatus, NumberMessage, FlatTrace, ListTrace]
"""


def test_a_plugin_result_with_odd_fields_is_a_row_not_a_crash(tmp_path: Path) -> None:
    plugin = write_plugin(tmp_path, "odd_results", ODD_RESULTS)
    names = ["plugin_odd_status", "plugin_number_message", "plugin_flat_trace"]
    args = ["run", "--suite", "paper", "--plugin", str(plugin), "--out", str(tmp_path)]
    for name in [*names, "plugin_list_trace"]:
        args += ["--method", name]
    assert main([*args, "--quiet", "--no-report", "--no-reference"]) == 0
    frame = read_results(tmp_path / "results.csv")
    first = {name: rows.iloc[0] for name, rows in frame.groupby("method")}
    assert first["plugin_odd_status"]["status"] == "error"
    assert "returned status='weird', not one of converged" in first["plugin_odd_status"]["message"]
    assert first["plugin_number_message"]["status"] == "max_iter"
    assert str(first["plugin_number_message"]["message"]) == "12345"
    assert first["plugin_flat_trace"]["status"] == "error"
    assert (
        "level_energy_trace of shape (5,), expected (rows, 2)"
        in (first["plugin_flat_trace"]["message"])
    )
    assert first["plugin_list_trace"]["status"] == "max_iter"  # a list of rows is a trace
