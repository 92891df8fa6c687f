"""results.csv: typed columns written by the run, and the one reader that gives them back."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
from _paths import REPO

from ikbench.bench import schema
from ikbench.bench.results import (
    format_vector,
    ordered_columns,
    parse_vector,
    read_results,
    results_frame,
    significant,
    write_results,
)
from ikbench.bench.run.batch import run
from ikbench.methods import parse_method_spec
from ikbench.problems import build_suite, paper_problems


def test_the_reader_gives_back_typed_values(tmp_path):
    problems = [paper_problems()[0], build_suite("multilevel", 1)[0]]
    variants = [parse_method_spec(s) for s in ("multiplier:alpha=0.3", "spring_zeta")]
    rows = [s.row for s in run(problems, variants, quiet=True)]
    frame = read_results(write_results(rows, tmp_path))
    assert frame["verified"].dtype == bool and frame["iterations"].dtype == int
    assert list(frame["param_alpha"]) == [0.3, None, 0.3, None]
    assert list(frame["param_delta"]) == ["problem"] * 4
    assert list(frame["non_default_params"]) == [("alpha",), (), ("alpha",), ()]
    assert list(frame["stop_levels"]) == [(0,), (0,), (0, 1), (0, 1)]
    assert (
        list(frame["stop_energy_tol"][:2]) == [0.1, 0.1]
        and frame["stop_energy_tol"][2:].isna().all()
    )
    assert np.allclose(frame["stop_position_tol_mm"][2:], 0.1)  # 0.1 mm whatever the unit
    assert frame["tags"][0] == ("paper", "test1")
    for i, row in enumerate(rows):  # a row in memory holds what the file gives back
        q = frame["q_final_rad"][i]
        assert isinstance(row["q_final_rad"], np.ndarray) and isinstance(q, np.ndarray)
        np.testing.assert_array_equal(q, row["q_final_rad"])
        assert row["tags"] == frame["tags"][i] and row["stop_levels"] == frame["stop_levels"][i]
    pd.testing.assert_frame_equal(results_frame(rows), frame)


def test_columns_are_grouped_identity_method_outcome_levels_targets_provenance():
    columns = ["versions", "env_id", "t1_level", "energy_l1", "t0_frame", "param_b", "status",
               "extra", "energy_l0", "pos_err_mm_l0", "problem_id", "param_a", "method",
               "trace_energy_l0"]  # fmt: skip
    assert ordered_columns(columns) == [
        "problem_id", "method", "param_a", "param_b", "status", "energy_l0", "pos_err_mm_l0",
        "energy_l1", "t0_frame", "t1_level", "trace_energy_l0", "env_id", "versions", "extra",
    ]  # fmt: skip


def test_an_empty_file_reads_as_an_empty_frame(tmp_path):
    (tmp_path / "results.csv").write_text("\n")
    assert read_results(tmp_path / "results.csv").empty


DOC = REPO / "docs" / "reports.md"


def _documented_columns(text: str) -> list[str]:
    """The column names of the generated table in docs/reports.md."""
    table = text.split(schema.TABLE_BEGIN)[1].split(schema.TABLE_END)[0]
    return re.findall(r"^\| `([^`]+)` \|", table, flags=re.MULTILINE)


def test_the_documented_columns_are_the_declared_ones():
    text = DOC.read_text()
    documented, declared = _documented_columns(text), [c.name for c in schema.COLUMNS]
    assert sorted(set(declared) - set(documented)) == []  # every declared column documented
    assert sorted(set(documented) - set(declared)) == []  # every documented column declared
    assert schema.with_table(text) == text, "run: python -m ikbench.bench.schema --write " + str(
        DOC
    )


def test_pattern_columns_match_their_instances_only():
    assert schema.column_of("energy_gap_l12").name == "energy_gap_l{L}"
    assert schema.column_of("t3_target_mm").dtype == "vector"
    assert schema.column_of("param_alpha").dtype == "param"
    assert schema.column_of("energy_l") is None and schema.column_of("unknown") is None
    assert schema.column_of("trace_energy_l0").digits == 6


def test_significant_gives_the_numbers_format_vector_writes():
    # the vector columns' rounding: value by value, format(v, ".{d}g") read back, bit for
    # bit, whatever the magnitude (subnormals, the largest float), sign of zero or non-finite
    rng = np.random.default_rng(7)
    specials = [np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, 1.7976931348623157e308, 0.1]
    cases = [np.array(specials), np.zeros(0), np.ones((2, 3)) / 3.0, [0.25, 1e-7]]
    cases += [rng.standard_normal(7) * 10.0 ** rng.integers(-300, 300, 7) for _ in range(200)]
    for values in cases:
        for digits in (1, 6, 12, 17):
            flat = np.asarray(values, dtype=float).ravel()
            expected = np.array([float(format(v, f".{digits}g")) for v in flat.tolist()])
            got = significant(values, digits)
            assert got.dtype == np.float64 and got.shape == flat.shape
            assert got.tobytes() == expected.tobytes()
            assert parse_vector(format_vector(values, digits)).tobytes() == got.tobytes()
