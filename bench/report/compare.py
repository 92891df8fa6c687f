"""Two runs side by side: per method × family × robot, the change in success rate and the
median time ratio on the problems both runs hold, with paired tests, regressions flagged.

A problem is the same in both runs when its id and content hash agree. Success is compared
with McNemar's exact test on those problems, time with the Wilcoxon signed-rank test on the
problems both runs verified; a change is flagged only where its test gives p < 0.05, and a
slow-down only where the median ratio also exceeds ``time_threshold`` (a shared machine
makes timings of identical code differ by tens of percent).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ikbench.bench.report.applicable import applicable
from ikbench.bench.report.blocks import Section, note_block, table_block
from ikbench.bench.report.stats import ALPHA, mcnemar_p, rate, wilcoxon_p
from ikbench.bench.results import missing_column, read_checked_results

GROUP = ("method_label", "family", "robot")
ALL_ROBOTS = "all robots"
TIME_THRESHOLD = 1.25  # a slow-down below 25 % is not flagged, whatever its p-value
REGRESSION = "regression"
IMPROVEMENT = "improvement"


def _keyed(rows: pd.DataFrame) -> pd.DataFrame:
    rows = applicable(rows)
    key = rows["problem_id"].astype(str) + "|" + rows["problem_hash"].astype(str)
    return rows.assign(problem_key=key).drop_duplicates([*GROUP, "problem_key"])


def _group_change(a: pd.DataFrame, b: pd.DataFrame, time_threshold: float) -> dict:
    a, b = a.set_index("problem_key"), b.set_index("problem_key")
    common = a.index.intersection(b.index)
    sa = a.loc[common, "verified"].to_numpy(dtype=bool)
    sb = b.loc[common, "verified"].to_numpy(dtype=bool)
    ra, rb = rate(sa), rate(sb)
    both = sa & sb
    ta = a.loc[common, "wall_time_s"].to_numpy(dtype=float)[both]
    tb = b.loc[common, "wall_time_s"].to_numpy(dtype=float)[both]
    ratio = float(np.median(tb / ta)) if both.any() else math.nan
    p_success, p_time = mcnemar_p(sa, sb), wilcoxon_p(tb, ta)
    flags = []
    if p_success < ALPHA:
        flags.append(REGRESSION if rb.value < ra.value else IMPROVEMENT)
    if p_time < ALPHA and math.isfinite(ratio):
        if ratio > time_threshold:
            flags.append(REGRESSION)
        elif ratio < 1 / time_threshold:
            flags.append(IMPROVEMENT)
    verdict = REGRESSION if REGRESSION in flags else (IMPROVEMENT if flags else "")
    return {
        "problems": int(common.size),
        "success A": ra.value,
        "success A low": ra.low,
        "success A high": ra.high,
        "success B": rb.value,
        "success B low": rb.low,
        "success B high": rb.high,
        "success change": rb.value - ra.value if common.size else math.nan,
        "success p (McNemar)": p_success,
        "both solved": int(both.sum()),
        "median time ratio B/A": ratio,
        "time p (Wilcoxon)": p_time,
        "verdict": verdict,
    }


def compare_runs(
    a: pd.DataFrame, b: pd.DataFrame, time_threshold: float = TIME_THRESHOLD
) -> pd.DataFrame:
    """One row per method × family × robot of either run, then per method × family over all
    robots (``robot`` = ``all robots``, more problems, more power; see the module
    docstring); groups in one run only say so in ``verdict`` (``only in A`` / ``only in
    B``)."""
    a, b = _keyed(a), _keyed(b)
    pooled = [frame.assign(robot=ALL_ROBOTS) for frame in (a, b)]
    robots = pd.concat([a, b])["robot"].nunique()
    if robots > 1:
        a, b = pd.concat([a, pooled[0]]), pd.concat([b, pooled[1]])
    groups_a = {k: g for k, g in a.groupby(list(GROUP), sort=False)}
    groups_b = {k: g for k, g in b.groupby(list(GROUP), sort=False)}
    records = []
    for key in [*groups_a, *(k for k in groups_b if k not in groups_a)]:
        record = dict(zip(GROUP, key, strict=True))
        if key not in groups_b or key not in groups_a:
            record["verdict"] = "only in A" if key not in groups_b else "only in B"
            records.append(record)
            continue
        records.append({**record, **_group_change(groups_a[key], groups_b[key], time_threshold)})
    return pd.DataFrame(records)


def load_and_compare(
    csv_a: Path, csv_b: Path, time_threshold: float = TIME_THRESHOLD
) -> pd.DataFrame:
    """:func:`compare_runs` of two results files."""
    a, b = read_checked_results(csv_a), read_checked_results(csv_b)
    try:
        return compare_runs(a, b, time_threshold)
    except KeyError as exc:
        reader = "the comparison"
        error = missing_column(exc, a, csv_a, reader) or missing_column(exc, b, csv_b, reader)
        if error is None:
            raise
        raise error from None


def _interval(value: float, low: float, high: float) -> str:
    if not math.isfinite(value):
        return "–"
    return f"{100 * value:.1f} [{100 * low:.0f}, {100 * high:.0f}]"


def display_table(changes: pd.DataFrame) -> pd.DataFrame:
    """The change table for people: success in % with intervals, p-values, the verdict."""
    rows = []
    for _, c in changes.iterrows():
        compared = pd.notna(c.get("problems"))

        def value(name: str, c: pd.Series = c, compared: bool = compared) -> float:
            return float(c[name]) if compared else math.nan

        rows.append(
            {
                "method": c["method_label"],
                "family": c["family"],
                "robot": c["robot"],
                "problems": int(c["problems"]) if compared else "–",
                "success A [%]": _interval(
                    value("success A"), value("success A low"), value("success A high")
                ),
                "success B [%]": _interval(
                    value("success B"), value("success B low"), value("success B high")
                ),
                "change [points]": 100 * value("success change"),
                "McNemar p": value("success p (McNemar)"),
                "time B/A [–]": value("median time ratio B/A"),
                "Wilcoxon p": value("time p (Wilcoxon)"),
                "verdict": c["verdict"] or "no significant change",
            }
        )
    return pd.DataFrame(rows)


def compare_section(changes: pd.DataFrame, label_a: str, label_b: str) -> Section:
    """The page of ``ikbench compare``."""
    section = Section("compare", f"Changes from A ({label_a}) to B ({label_b})")
    if changes.empty:
        return section.nodata("neither run has rows")
    regressions = int((changes["verdict"] == REGRESSION).sum())
    improvements = int((changes["verdict"] == IMPROVEMENT).sum())
    section.blocks.append(
        note_block(
            f"{regressions} regression(s), {improvements} improvement(s) over "
            f"{len(changes)} method × family × robot groups. Success: McNemar's exact test on "
            "the problems both runs hold (same id and content hash); time: median ratio and "
            "Wilcoxon signed-rank test on the problems both verified; flagged at p < 0.05 "
            f"(a slow-down only beyond ×{TIME_THRESHOLD:g})."
        )
    )
    section.blocks.append(
        table_block(
            display_table(changes),
            "Per method × family × robot: success rate in A and B [%, 95 % Wilson interval], "
            "its change [percentage points], median wall-time ratio B/A [–], p-values, verdict",
        )
    )
    return section
