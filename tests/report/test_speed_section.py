"""The floor in every row and the report's speed section built from it."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ikbench.bench.report.speed_sections import MIN_ITERATIONS, SPEED, floor_table
from ikbench.bench.results import TIMING_COLUMNS, read_results


@pytest.mark.slow
def test_every_solved_row_carries_the_floor_of_its_process(paper_run):
    results = read_results(paper_run / "results.csv")
    assert "floor_time_per_iter_s" in TIMING_COLUMNS
    floors = results["floor_time_per_iter_s"]
    assert floors.notna().all()
    assert (floors > 0).all() and (floors < 1e-3).all()  # seconds, a pass is micro-seconds
    kinds = [block.kind for block in SPEED.build(results).blocks]
    assert "nodata" not in kinds and kinds.count("table") == 2


def test_floor_table_is_the_median_ratio_over_long_solves_only():
    rows = pd.DataFrame(
        {
            "method_label": ["a", "a", "a", "b"],
            "family": ["f", "f", "g", "f"],
            "iterations": [MIN_ITERATIONS, MIN_ITERATIONS + 5, 3, MIN_ITERATIONS],
            "time_per_iter_s": [4e-6, 6e-6, 1e-3, 2e-6],
            "floor_time_per_iter_s": [1e-6, 1e-6, 1e-6, 1e-6],
        }
    )
    table = floor_table(rows).set_index("method")
    assert math.isclose(table.loc["a", "f [×]"], 5.0)
    assert np.isnan(table.loc["a", "g [×]"])  # the 3-iteration solve is left out
    assert math.isclose(table.loc["b", "all families [×]"], 2.0)


def test_an_older_results_file_without_the_floor_says_so():
    rows = pd.DataFrame({"method_label": ["a"], "family": ["f"], "iterations": [200]})
    (block,) = SPEED.build(rows).blocks
    assert block.kind == "nodata" and "floor_time_per_iter_s" in block.caption
