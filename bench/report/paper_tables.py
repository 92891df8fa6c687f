"""The paper's Table 2 (iterations to V1 < 0.1), published numbers beside ours, and the
multiplier's alpha sweep, from typed result rows (:func:`ikbench.bench.results.read_results`).

A variant is chosen by its parameter columns and ``non_default_params`` (written by the
run), never by today's method registry, so an old results file renders as it did."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ikbench.bench.report.applicable import applicable
from ikbench.bench.results import PARAM_PREFIX

PAPER_TESTS = ("test1", "test2", "test3", "test4")
SINGULAR_ID = "paper/singular"
TABLE2_ALPHAS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)

# Table 2 of Sekiguchi & Takesue (2020), decoded from the seed text. The per-test values for
# alpha = 0.7 are lost in the text extraction (each row has one number fewer than the
# header; the column sums match the printed averages for alpha = 0.2 ... 0.6 in order), so
# only their average, 83.5, is known.
PUBLISHED_PROPOSED = {"test1": 31, "test2": 21, "test3": 15, "test4": 15, "average": 20.5}
PUBLISHED_MULTIPLIER: dict[float, dict[str, float]] = {
    0.2: {"test1": 64, "test2": 41, "test3": 58, "test4": 63, "average": 56.5},
    0.3: {"test1": 40, "test2": 58, "test3": 39, "test4": 45, "average": 45.5},
    0.4: {"test1": 29, "test2": 66, "test3": 32, "test4": 34, "average": 40.25},
    0.5: {"test1": 26, "test2": 77, "test3": 35, "test4": 28, "average": 41.5},
    0.6: {"test1": 28, "test2": 90, "test3": 72, "test4": 35, "average": 56.25},
    0.7: {
        "test1": math.nan,
        "test2": math.nan,
        "test3": math.nan,
        "test4": math.nan,
        "average": 83.5,
    },
}
ROW_NAMES = (*PAPER_TESTS, "average")


def paper_rows(results: pd.DataFrame) -> pd.DataFrame:
    """Applicable rows of the four paper tests, with a ``test`` column."""
    rows = applicable(results[results["problem_id"].isin([f"paper/{t}" for t in PAPER_TESTS])])
    rows = rows.copy()
    rows["test"] = rows["problem_id"].str.split("/").str[1]
    return rows


def _iterations_by_test(rows: pd.DataFrame) -> dict[str, float | None]:
    """Iterations per test: NaN where the solve did not converge, None where it was not run;
    the average where every test converged (else NaN, or None if one was not run)."""
    out: dict[str, float | None] = {}
    for test in PAPER_TESTS:
        match = rows[rows["test"] == test]
        if match.empty:
            out[test] = None
        elif match.iloc[0]["status"] != "converged":
            out[test] = math.nan
        else:
            out[test] = float(match.iloc[0]["iterations"])
    values = [out[t] for t in PAPER_TESTS]
    if any(v is None for v in values):
        out["average"] = None
    else:
        known = [v for v in values if v is not None]
        out["average"] = math.nan if any(math.isnan(v) for v in known) else float(np.mean(known))
    return out


def _minus(ours: float | None, published: float) -> float:
    return math.nan if ours is None else ours - published


def select_variant(rows: pd.DataFrame, method: str, **params: float) -> pd.DataFrame:
    """Rows of ``method`` whose parameters are the defaults except ``params`` (numbers)."""
    chosen = rows[rows["method"] == method]
    keep = chosen["non_default_params"].map(lambda names: set(names) <= set(params))
    for key, value in params.items():
        values = chosen.get(PARAM_PREFIX + key, pd.Series(None, index=chosen.index))
        keep &= values.map(lambda v, value=value: v is not None and math.isclose(float(v), value))
    return chosen[keep.astype(bool)]


def table2(results: pd.DataFrame, alphas: tuple[float, ...] = TABLE2_ALPHAS) -> pd.DataFrame:
    """Table 2 with a (method, source) column index: source is ``paper``, ``ours``, ``diff``.

    ``ours`` is NaN where our solve did not converge within the cap and None where it was
    not run; ``diff`` = ours - paper.
    """
    rows = paper_rows(results)
    columns: dict[tuple[str, str], dict[str, float | None]] = {}

    def add(label: str, published: dict[str, float], ours: dict[str, float | None]) -> None:
        columns[(label, "paper")] = dict(published)
        columns[(label, "ours")] = ours
        columns[(label, "diff")] = {k: _minus(ours[k], published[k]) for k in ROW_NAMES}

    add("proposed", PUBLISHED_PROPOSED, _iterations_by_test(select_variant(rows, "spring_zeta")))
    for alpha in alphas:
        published = PUBLISHED_MULTIPLIER.get(alpha, dict.fromkeys(ROW_NAMES, math.nan))
        ours = _iterations_by_test(select_variant(rows, "multiplier", alpha=alpha))
        add(f"alpha={float(alpha)!r}", published, ours)
    frame = pd.DataFrame(columns, index=list(ROW_NAMES), dtype=object)
    frame.columns = pd.MultiIndex.from_tuples(frame.columns, names=["method", "source"])
    return frame


def alpha_sweep(results: pd.DataFrame) -> pd.DataFrame:
    """Multiplier iterations per test for every alpha present (the robustness claim)."""
    rows = paper_rows(results)
    multiplier = rows[rows["method"] == "multiplier"]
    alphas = sorted({float(a) for a in multiplier.get(PARAM_PREFIX + "alpha", ())})
    data = {
        f"alpha={float(a)!r}": _iterations_by_test(select_variant(rows, "multiplier", alpha=a))
        for a in alphas
    }
    return pd.DataFrame(data, index=list(ROW_NAMES), dtype=object)


def format_iterations(value: float | None, average: bool = False) -> str:
    """Counts as integers, averages (``average=True``) always with two decimals,
    non-converged as ``n/c``, a solve that was not run as ``not run``."""
    if value is None:
        return "not run"
    if math.isnan(value):
        return "n/c"
    return f"{value:.2f}" if average or not float(value).is_integer() else f"{value:.0f}"


def format_iteration_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """Every cell by :func:`format_iterations`; the ``average`` row or column with two
    decimals."""
    return pd.DataFrame(
        {
            column: [
                format_iterations(v, average=row == "average" or column == "average")
                for row, v in frame[column].items()
            ]
            for column in frame.columns
        },
        index=frame.index,
    )


def _format_diff(value: float, average: bool) -> str:
    if math.isnan(value):
        return ""
    return f"{value:+.2f}" if average else f"{value:+.0f}"


def format_table2(frame: pd.DataFrame) -> str:
    """Plain-text rendering for the terminal (``-`` where the paper gives no number)."""
    return table2_cells(frame).to_string()


def table2_cells(frame: pd.DataFrame) -> pd.DataFrame:
    """:func:`table2` as display strings: ``-`` no published number, ``n/c``, signed diff."""
    shown = frame.copy()
    averages = [name == "average" for name in frame.index]
    for column in shown.columns:
        source = column[1]
        shown[column] = [
            ("-" if source == "paper" and math.isnan(v) else format_iterations(v, average))
            if source != "diff"
            else _format_diff(v, average)
            for v, average in zip(frame[column], averages, strict=True)
        ]
    return shown


def table2_compact(frame: pd.DataFrame) -> pd.DataFrame:
    """:func:`table2` with one row per method and one cell per test: ``paper / ours (diff)``
    (narrow enough for a page; the terminal shows the full :func:`table2_cells`)."""
    cells = table2_cells(frame)
    methods = list(dict.fromkeys(cells.columns.get_level_values(0)))
    data = {}
    for method in methods:
        paper, ours, diff = (cells[(method, source)] for source in ("paper", "ours", "diff"))
        data[method] = [
            f"{p} / {o}" + (f" ({d})" if d else "")
            for p, o, d in zip(paper, ours, diff, strict=True)
        ]
    table = pd.DataFrame(data, index=cells.index).T
    table.index.name = "method"
    table.columns = [f"{name} paper / ours (diff)" for name in table.columns]
    return table


def methods_on_paper_tests(results: pd.DataFrame) -> pd.DataFrame:
    """Every method variant on Tests 1-4: iterations per test (NaN = not converged), their
    average, and the median solve wall time in ms; multiplier variants other than the
    default alpha are left to :func:`alpha_sweep`; methods that cannot take the tests
    (``not_applicable`` rows) are left out."""
    rows = paper_rows(results)
    data = {}
    for label, group in rows.groupby("method_label", sort=False):
        first = group.iloc[0]
        if first["method"] == "multiplier" and "alpha" in first["non_default_params"]:
            continue
        by_test = _iterations_by_test(group)
        by_test["median wall time [ms]"] = float(group["wall_time_s"].median() * 1e3)
        data[label] = by_test
    return pd.DataFrame(data).T


def singular_table(results: pd.DataFrame) -> pd.DataFrame:
    """The singular test's applicable rows: method, iterations, final V1, its true minimum
    V1* and V1/V1* (energies in the problem's unit; ``not_applicable`` rows left out)."""
    rows = applicable(results[results["problem_id"] == SINGULAR_ID])
    shown = rows[["method_label", "iterations", "energy_l0", "energy_ref_l0"]].copy()
    shown["V1/V1*"] = shown["energy_l0"] / shown["energy_ref_l0"]
    return shown.rename(columns={"energy_l0": "V1", "energy_ref_l0": "V1*"})
