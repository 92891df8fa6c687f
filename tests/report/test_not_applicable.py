"""``not_applicable`` rows (no solve was made) appear in no result table, figure or console
table as if they had run: checked on the data the sections and the console build."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pandas as pd
import pytest
from _report_data import synthetic_results

from ikbench.bench.cli import main
from ikbench.bench.cli.run import print_paper_tables
from ikbench.bench.report import (
    family_sections,
    figures,
    paper_sections,
    protocol_sections,
    speed_sections,
    verdict,
)
from ikbench.bench.report.applicable import not_applicable_note
from ikbench.bench.report.page import RESULT_SECTIONS, VERDICT
from ikbench.bench.report.paper_tables import alpha_sweep, methods_on_paper_tests, singular_table
from ikbench.bench.report.summary import summary_table
from ikbench.bench.results import read_results

SINGLE_POSE = ("rtb_lm", "tracik")  # not_applicable on every paper problem (two targets)
ONLY_REFUSED = "delta_method"  # a synthetic method whose every row is not_applicable
PARTLY_REFUSED = "gamma_method"  # some of its synthetic rows are not_applicable
SENTINEL = 98765.4321  # the numbers of the synthetic not_applicable rows
SECTION_MODULES = (verdict, paper_sections, family_sections, protocol_sections, speed_sections)
PLOTS = (
    "alpha_iterations",
    "convergence",
    "postures",
    "profiles",
    "tolerance_curves",
    "gap_boxes",
    "budget_curves",
)


def _synthetic_with_refusals() -> pd.DataFrame:
    """The synthetic families, a copy of ``reachable`` as ``pose``, an all-refused method
    and a partly refused one; refused rows carry :data:`SENTINEL` numbers."""
    rows = synthetic_results(problems_per_robot=4)
    pose = rows[rows["family"] == "reachable"].copy()
    pose["family"] = pose["suite"] = "pose"
    pose["problem_id"] = pose["problem_id"].str.replace("reachable", "pose")
    rows = pd.concat([rows, pose], ignore_index=True)
    rows["time_to_success_s"] = rows["wall_time_s"].where(rows["verified"])
    rows["budget_ms"], rows["restarts"] = np.nan, 0
    refused = rows[rows["method"] == "alpha_method"].assign(
        method=ONLY_REFUSED, method_label=ONLY_REFUSED
    )
    rows = pd.concat([rows, refused], ignore_index=True)
    partly = (rows["method"] == PARTLY_REFUSED) & (rows.groupby("method").cumcount() % 3 == 0)
    refused_rows = partly | (rows["method"] == ONLY_REFUSED)
    sentinel_columns = ["pos_err_mm_l0", "rot_err_deg_l0", "energy_l1", "energy_gap_l1"]
    sentinel_columns += ["wall_time_s", "time_per_iter_s", "time_to_success_s"]
    rows.loc[refused_rows, sentinel_columns] = SENTINEL
    rows.loc[refused_rows, ["status", "verified", "iterations"]] = ["not_applicable", True, 0]
    return rows


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """A real paper run with the single-pose peers, beside the synthetic families."""
    out = tmp_path_factory.mktemp("not-applicable")
    methods = ["spring_zeta", "multiplier", *SINGLE_POSE]
    args = ["run", "--suite", "paper", "--out", str(out / "run"), "--quiet", "--no-report"]
    assert main([*args, *(a for m in methods for a in ("--method", m))]) == 0
    paper = pd.read_csv(out / "run" / "results.csv", dtype=str, keep_default_na=False)
    combined = pd.concat([paper, _synthetic_with_refusals().astype(str)], ignore_index=True)
    combined.replace("nan", "").to_csv(out / "results.csv", index=False)
    return read_results(out / "results.csv")


def _strings(value: Any) -> Iterator[str]:
    if isinstance(value, pd.DataFrame):
        yield from map(str, value.columns)
        yield from map(str, value.index)
        yield from map(str, value.to_numpy().ravel())
    elif isinstance(value, dict):
        for key, item in value.items():
            yield str(key)
            yield from _strings(item)
    elif isinstance(value, list | tuple):
        for item in value:
            yield from _strings(item)
    elif isinstance(value, str):
        yield value


def _numbers(value: Any) -> Iterator[float]:
    if isinstance(value, pd.DataFrame):
        yield from value.select_dtypes("number").to_numpy(dtype=float).ravel()
    elif isinstance(value, dict):
        for item in value.values():
            yield from _numbers(item)
    elif isinstance(value, list | tuple):
        for item in value:
            yield from _numbers(item)
    elif isinstance(value, np.ndarray) and value.dtype.kind in "fi":
        yield from value.ravel().astype(float)


def _recorder(store: list, original: Callable, name: str) -> Callable:
    def record(*args: Any, **kwargs: Any) -> Any:
        store.append((name, args, kwargs))
        return original(*args, **kwargs)

    return record


@pytest.fixture(scope="module")
def shown(results) -> list[tuple[str, tuple, dict]]:
    """Every table the report's sections build and every figure's data, as passed on."""
    store: list = []
    with pytest.MonkeyPatch.context() as patch:
        for module in SECTION_MODULES:
            patch.setattr(module, "table_block", _recorder(store, module.table_block, "table"))
        for name in PLOTS:
            patch.setattr(figures, name, _recorder(store, getattr(figures, name), name))
        sections = [spec.build(results) for spec in (VERDICT, *RESULT_SECTIONS)]
    assert all(section.blocks for section in sections)
    return [item for item in store if not str(item[1][1:2]).startswith("('Coverage")]


@pytest.mark.slow
def test_the_sections_show_no_refused_method_and_no_refused_number(shown):
    kinds = {name for name, _, _ in shown}
    assert {"table", "postures", "tolerance_curves", "budget_curves", "profiles"} <= kinds
    for name, args, kwargs in shown:
        data = [args[0] if name == "table" else args, kwargs]
        texts = list(_strings(data))
        for label in (*SINGLE_POSE, ONLY_REFUSED):
            assert not any(label in text for text in texts), (name, label)
        assert SENTINEL not in set(_numbers(data)), name


@pytest.mark.slow
def test_the_partly_refused_method_is_shown_on_its_other_rows(shown):
    texts = [t for name, args, _ in shown if name == "tolerance_curves" for t in _strings(args)]
    assert PARTLY_REFUSED in texts


@pytest.mark.slow
def test_the_sections_name_the_methods_they_left_out(results):
    postures = paper_sections.POSTURES.build(results)
    notes = [block.caption for block in postures.blocks if block.kind == "note"]
    assert any(note.startswith("Not applicable") and "rtb_lm, tracik" in note for note in notes)
    assert "rtb_lm" in not_applicable_note(results) and "(4 methods" in not_applicable_note(results)


@pytest.mark.slow
def test_the_console_paper_tables_show_no_refused_method(results, capsys):
    assert singular_table(results)["method_label"].tolist() == ["spring_zeta", "multiplier"]
    for frame in (methods_on_paper_tests(results), alpha_sweep(results)):
        assert not set(map(str, frame.index)) & set(SINGLE_POSE)
    print_paper_tables(results)
    lines = capsys.readouterr().out.splitlines()
    mentions = [line for line in lines if any(label in line for label in SINGLE_POSE)]
    assert mentions == ["not applicable (no solve; left out): rtb_lm, tracik (2 methods, 10 rows)"]


@pytest.mark.slow
def test_the_summary_counts_refused_rows_and_shows_no_group_of_refused_rows_only(results):
    summary = summary_table(results)
    refused = summary[summary["method_label"] == ONLY_REFUSED]
    assert (refused["solves"] == 0).all() and (refused["not_applicable"] > 0).all()
    partly = summary[summary["method_label"] == PARTLY_REFUSED]
    assert (partly["not_applicable"] > 0).any() and (partly["solves"] > 0).all()
