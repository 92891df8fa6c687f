"""The run pipeline from Python (no argparse), the store against results.csv, and resuming
a finished run."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ikbench.bench import schema
from ikbench.bench.cli import main
from ikbench.bench.results import ENVIRONMENT, TIMING_COLUMNS, read_results, results_frame
from ikbench.bench.run import reference_pass, solve
from ikbench.bench.run.pipeline import RunSettings, run_suite
from ikbench.bench.run.plan import Selection
from ikbench.bench.run.store import STORE_NAME, ResultStore, read_lines, typed_row
from ikbench.problems import evaluate, paper_problems

METHODS = ["spring_zeta", "multiplier:alpha=0.4", "hqp"]
TRACES = {"trace_energy_l0", "trace_energy_l1"}


def untimed(frame: pd.DataFrame) -> pd.DataFrame:
    """The columns two runs of a suite agree on, as text (vectors exactly as written)."""
    kept = frame.drop(columns=[c for c in TIMING_COLUMNS if c in frame])
    return kept.astype(str).reset_index(drop=True)


@pytest.fixture(scope="module")
def paper_api_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[pd.DataFrame, Path]:
    """The paper suite with three methods, run by :func:`run_suite`: (frame, directory)."""
    out = tmp_path_factory.mktemp("api")
    chosen = Selection(suites=["paper"], methods=METHODS)
    return run_suite(chosen, RunSettings(out_dir=out, report=False)), out


@pytest.mark.slow
def test_the_paper_suite_runs_through_the_python_api(paper_api_run, tmp_path):
    frame, out = paper_api_run
    problems = {p.id: p for p in paper_problems()}
    assert len(frame) == len(problems) * len(METHODS)
    assert set(frame["problem_id"]) == set(problems) and set(frame["method_label"]) == set(METHODS)
    for row in frame.itertuples():  # the frame's verdicts are the evaluator's
        evaluation = evaluate(problems[row.problem_id], row.q_final_rad)
        assert row.verified == evaluation.converged
        np.testing.assert_allclose(row.energy_l0, evaluation.level_energy[0], rtol=1e-6, atol=1e-9)
    assert frame["verified"].sum() >= 8  # the four reachable tests, by most methods
    assert frame["energy_ref_l1"].notna().any()  # the reference pass ran
    pd.testing.assert_frame_equal(frame, read_results(out / "results.csv"))
    cli = ["run", "--suite", "paper", *(a for m in METHODS for a in ("--method", m))]
    assert main([*cli, "--quiet", "--no-report", "--out", str(tmp_path)]) == 0
    pd.testing.assert_frame_equal(untimed(frame), untimed(read_results(tmp_path / "results.csv")))


@pytest.mark.slow
def test_results_jsonl_holds_the_columns_and_values_of_results_csv(paper_run):
    out = paper_run
    rows, records = read_lines(out / STORE_NAME)
    from_csv = read_results(out / "results.csv")  # traces.csv.gz joined back
    columns = set().union(*(row.keys() for row in rows)) - {ENVIRONMENT}
    assert columns == set(from_csv.columns)
    assert {f"energy_ref_l{level}" for level in (0, 1)} <= columns
    from_store = results_frame([typed_row(row) for row in rows])[list(from_csv.columns)]
    # the store is in the order the solves finished (grouped by method), the CSV in job order
    key = ["suite", "problem_id", "method_label"]
    assert not from_csv.duplicated(key).any()
    in_order = from_store.set_index(key).loc[pd.MultiIndex.from_frame(from_csv[key])]
    from_store = in_order.reset_index()[list(from_csv.columns)]
    pd.testing.assert_frame_equal(untimed(from_store), untimed(from_csv))
    assert {record["problem_id"] for record in records} == {p.id for p in paper_problems()}


@pytest.mark.slow
def test_every_column_of_a_paper_run_is_declared(paper_run):
    out = paper_run
    rows, _ = read_lines(out / STORE_NAME)
    names = set().union(*(row.keys() for row in rows)) | set(read_results(out / "results.csv"))
    assert names >= TRACES and "posture_final_mm" in names
    assert [name for name in sorted(names) if schema.column_of(name) is None] == []


def _counting(monkeypatch, module: object, name: str) -> list[int]:
    """Count the calls of ``module.name`` (a one-element list)."""
    calls = [0]
    original: Callable = getattr(module, name)

    def counted(*args, **kwargs):
        calls[0] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


@pytest.mark.slow
def test_resuming_a_finished_run_solves_and_polishes_nothing(tmp_path, monkeypatch, capsys):
    solves = _counting(monkeypatch, solve, "time_single")  # every start of a job, either path
    polishes = _counting(monkeypatch, reference_pass, "best_known")
    out = tmp_path / "run"
    args = ["run", "--suite", "paper", "--method", "spring_zeta", "--quiet", "--no-report"]
    assert main([*args, "--out", str(out)]) == 0
    assert solves[0] == len(paper_problems()) and polishes[0] == len(paper_problems())
    first = read_results(out / "results.csv")
    solves[0] = polishes[0] = 0
    assert main(["run", "--resume", str(out)]) == 0  # finished: says so and stops
    assert "is complete" in capsys.readouterr().err
    assert (solves[0], polishes[0]) == (0, 0)
    (out / "run.json").unlink()  # as if killed after the reference pass: every step runs
    shutil.copy(out / "results.csv", tmp_path / "first.csv")
    assert main(["run", "--resume", str(out)]) == 0
    assert (solves[0], polishes[0]) == (0, 0)
    again = read_results(out / "results.csv")
    pd.testing.assert_frame_equal(untimed(again), untimed(first))
    assert again["energy_ref_l1"].notna().all()


def test_the_store_gives_back_arrays_and_tuples_and_reads_an_older_stores_text(tmp_path):
    row = {"suite": "s", "problem_hash": "h", "method": "m", "q_final_rad": np.array([0.5, -1.0])}
    row |= {"posture_parents": np.array([-1, 0]), "tags": ("a", "b"), "stop_levels": (0, 1)}
    with ResultStore(tmp_path) as store:
        store.append(row)
    older = {**row, "q_final_rad": "0.5 -1", "tags": "a b", "stop_levels": "0 1"}
    older |= {"posture_parents": "-1 0", "suite": "older"}
    with (tmp_path / STORE_NAME).open("a") as file:
        file.write(json.dumps(older) + "\n")
    for stored in ResultStore(tmp_path, resume=True).rows:
        assert isinstance(stored["q_final_rad"], np.ndarray)
        np.testing.assert_array_equal(stored["q_final_rad"], row["q_final_rad"])
        assert stored["posture_parents"].dtype.kind == "i"
        np.testing.assert_array_equal(stored["posture_parents"], [-1, 0])
        assert (stored["tags"], stored["stop_levels"]) == (("a", "b"), (0, 1))


def test_a_rewrite_replaces_rows_keeps_their_order_and_adds_records(tmp_path):
    rows = [{"suite": "s", "problem_hash": h, "method": "m", "energy_ref_l0": None} for h in "ab"]
    with ResultStore(tmp_path) as store:
        for row in rows:
            store.append(row)
        store.rewrite(
            [{**rows[1], "energy_ref_l0": 2.0}], [{"problem_id": "p", "problem_hash": "b"}]
        )
        store.append({**rows[0], "problem_hash": "c"})
    kept, records = read_lines(tmp_path / STORE_NAME)
    assert [(r["problem_hash"], r["energy_ref_l0"]) for r in kept] == [
        ("a", None),
        ("b", 2.0),
        ("c", None),
    ]
    assert records == [{"problem_id": "p", "problem_hash": "b"}]
    assert ResultStore(tmp_path, resume=True).references == {("p", "b"): records[0]}
