"""The ``ikbench`` command line, end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from ikbench.bench.cli import main


@pytest.mark.slow
def test_run_paper_suite_writes_results_and_prints_table2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "run",
            "--suite",
            "paper",
            "--method",
            "spring_zeta",
            "--method",
            "multiplier:alpha=0.4",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "Table 2" in out and "proposed" in out and "alpha=0.4" in out
    frame = pd.read_csv(tmp_path / "results.csv")
    assert len(frame) == 10  # 5 problems x 2 variants
    required = [
        "problem_id", "family", "robot", "method", "param_alpha", "status", "iterations",
        "wall_time_s", "energy_l0", "t0_pos_err_mm", "t0_rot_err_deg", "t1_pos_err_mm",
    ]  # fmt: skip
    assert set(required) <= set(frame.columns)
    assert set(frame.problem_id) == {f"paper/test{i}" for i in range(1, 5)} | {"paper/singular"}
    metadata = json.loads((tmp_path / "run.json").read_text())
    assert "machine" in metadata and "versions" in metadata


def test_bad_method_spec_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", "--suite", "paper", "--method", "spring:beta=1", "--out", str(tmp_path)])
    assert code == 2
    assert "no parameter 'beta'" in capsys.readouterr().err


def test_unknown_suite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--suite", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown suite 'nope'" in capsys.readouterr().err


def test_list_shows_parameters(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "spring_zeta" in out and "zeta0 = 1.0" in out and "alpha = 0.4" in out
