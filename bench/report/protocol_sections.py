"""The practitioners' protocol (TRAC-IK's and MoveIt's benchmarks): success rate of the
``pose`` problems against a time budget per query, with 95 % Wilson intervals, beside the
numbers TRAC-IK publishes (labelled as published: another machine, another sample)."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd

from ikbench.bench.report import figures
from ikbench.bench.report.blocks import Section, SectionSpec, figure_block, note_block, table_block
from ikbench.bench.report.stats import paired_comparison, rate
from ikbench.bench.report.styles import method_styles

POSE_FAMILIES = ("pose", "pose-random-start")
BUDGETS_MS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
TABLE_BUDGETS_MS = (5.0, 20.0)
# TRAC-IK's README: 10 000 random poses, success at 1e-5, a 5 ms budget; (success %, mean ms).
PUBLISHED = {
    "ur5": {"KDL": (35.88, 3.30), "KDL-RR": (88.69, 0.78), "TRAC-IK": (99.55, 0.42)},
    "panda": {"KDL": (61.77, 2.14), "KDL-RR": (92.67, 0.85), "TRAC-IK": (99.70, 0.38)},
}
PUBLISHED_SOURCE = "published"


def success_within(rows: pd.DataFrame, budget_ms: float) -> np.ndarray:
    """Whether each row's verified solve ended within ``budget_ms`` of solve time."""
    return (rows["time_to_success_s"].to_numpy(dtype=float) * 1e3 <= budget_ms) & rows[
        "verified"
    ].to_numpy(dtype=bool)


def _curves(rows: pd.DataFrame, budgets: np.ndarray) -> dict[str, np.ndarray]:
    """Per method: rows (budget) of (rate, low, high)."""
    return {
        label: np.array([_triple(rate(success_within(group, b))) for b in budgets])
        for label, group in rows.groupby("method_label", sort=False)
    }


def _triple(r) -> tuple[float, float, float]:
    return r.value, r.low, r.high


def _budgets(rows: pd.DataFrame) -> np.ndarray:
    """The figure's budgets: up to the run's budget (or its longest solve)."""
    run_budget = rows["budget_ms"].max()
    top = run_budget if np.isfinite(run_budget) else rows["wall_time_s"].max() * 1e3
    budgets = [b for b in BUDGETS_MS if b <= top]
    return np.array(budgets or [top])


def _method_record(robot: str, label: str, group: pd.DataFrame) -> dict:
    record = {"robot": robot, "method": label, "problems": len(group)}
    for budget in TABLE_BUDGETS_MS:
        record[f"success within {budget:g} ms"] = rate(success_within(group, budget)).text()
    solved = group.loc[group["verified"], "time_to_success_s"]
    record["mean time to success [ms]"] = 1e3 * float(solved.mean()) if len(solved) else np.nan
    record["restarts per query (mean)"] = float(group["restarts"].mean())
    return record


def _table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per robot: each method's record, then TRAC-IK's published rows for that robot."""
    records = []
    for robot, by_robot in rows.groupby("robot", sort=False):
        for label, group in by_robot.groupby("method_label", sort=False):
            records.append(_method_record(robot, label, group))
        for name, (percent, mean_ms) in PUBLISHED.get(robot, {}).items():
            records.append(
                {
                    "robot": robot,
                    "method": f"{name}: {PUBLISHED_SOURCE}",
                    "problems": 10000,
                    f"success within {TABLE_BUDGETS_MS[0]:g} ms": f"{percent:.2f} %",
                    "mean time to success [ms]": mean_ms,
                }
            )
    return pd.DataFrame(records)


def _paired_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Every pair of methods per family and robot (success and time to success)."""
    records = []
    for (family, robot), group in rows.groupby(["family", "robot"], sort=False):
        labels = list(dict.fromkeys(group["method_label"]))
        for a, b in combinations(labels, 2):
            c = paired_comparison(group, a, b, time="time_to_success_s")
            records.append(
                {
                    "family": family,
                    "robot": robot,
                    "A vs B": f"{a} vs {b}",
                    "queries": c.n,
                    "only A solved": c.a_only,
                    "only B solved": c.b_only,
                    "McNemar p": c.success_p,
                    "median time A/B [–]": c.time_ratio,
                    "Wilcoxon p": c.time_p,
                    "supported statement": "; ".join(c.statements()) or "no difference shown",
                }
            )
    return pd.DataFrame(records)


def _protocol(section: Section, results: pd.DataFrame) -> Section:
    rows = results[results["family"].isin(POSE_FAMILIES)]
    if rows.empty:
        return section.nodata("no 'pose' rows in the CSV (run --suite pose)")
    styles = method_styles(results)
    for family, group in rows.groupby("family", sort=False):
        budgets = _budgets(group)
        panels = {robot: _curves(g, budgets) for robot, g in group.groupby("robot", sort=False)}
        fig = figures.budget_curves(panels, budgets, styles)
        caption = (
            f"Family {family}: fraction of queries [–] whose verified solve ended within the "
            "time budget [ms, log], per robot and method; bands: 95 % Wilson intervals"
        )
        section.blocks.append(figure_block(fig, caption, heading=f"Family: {family}"))
        section.blocks.append(
            table_block(
                _table(group),
                f"Family {family}: success within 5 and 20 ms of solve time [%, 95 % Wilson "
                "interval, n], mean time of the verified solves [ms] and restarts, per robot "
                "and method; 'published' rows are TRAC-IK's README (10 000 poses, 1e-5, a 5 ms "
                "budget) on its own machine, not measured here",
            )
        )
    paired = _paired_table(rows)
    if not paired.empty:
        section.blocks.append(
            table_block(
                paired,
                "Paired comparisons on the same queries, per family and robot: queries only "
                "one method solved and McNemar's exact p; median time ratio [–] and the "
                "Wilcoxon signed-rank p on queries both solved; a statement only where p < 0.05",
                heading="Paired comparisons",
            )
        )
    section.blocks.append(
        note_block(
            "A query restarts from seeded random configurations (the same for every method) "
            "until the common evaluator confirms the pose within TRAC-IK's tolerance or the "
            "budget is spent; the budget is checked between starts. Runs without --budget-ms "
            "make one start per query."
        )
    )
    return section


PROTOCOL = SectionSpec(
    "protocol",
    "Success rate against the time budget (TRAC-IK protocol, pose problems)",
    _protocol,
    "TRAC-IK's benchmark: random reachable tool poses, success at 1e-5 m and rad, restarts "
    "within a time budget per query.",
    families=POSE_FAMILIES,
)
