"""Report sections over every family: summaries, profiles, tolerance curves, priority gap.

Levels are numbered from 0 (the highest priority); the paper's V2 is the energy of level 1.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ikbench.bench.report import figures
from ikbench.bench.report.blocks import Section, SectionSpec, figure_block, note_block, table_block
from ikbench.bench.report.profiles import (
    PROFILE_METRICS,
    cost_matrix,
    performance_profile,
    performance_ratios,
    tau_grid,
)
from ikbench.bench.report.styles import method_styles
from ikbench.bench.report.summary import (
    SGM_SHIFT_S,
    coverage_matrix,
    summary_table,
    with_family_labels,
)

CONFLICT_FAMILY = "conflict"
GAP_LEVEL = 1  # the second priority level (the paper's V2)


def _by_family(rows: pd.DataFrame):
    """(family, rows) per family in first-seen order; problems without one under
    :data:`~ikbench.bench.report.summary.NO_FAMILY` (:func:`with_family_labels`)."""
    for family, group in with_family_labels(rows).groupby("family", sort=False):
        yield str(family), group


def _labels(rows: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(rows["method_label"].astype(str)))


def _percent_interval(row: pd.Series) -> str:
    """``85.0 [78.1, 90.3]``: the success rate and its 95 % Wilson interval, in %."""
    if not np.isfinite(row["success_rate"]):
        return "–"
    low, high = row["success_rate_ci95_low"], row["success_rate_ci95_high"]
    return f"{100 * row['success_rate']:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def _success_table(summary: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "robot": summary["robot"],
            "method": summary["method_label"],
            "problems": summary["problems"],
            "not applicable": summary["not_applicable"],
            "success [%] (95 % CI)": summary.apply(_percent_interval, axis=1),
            "iterations median [–]": summary["iterations_median"],
            "iterations p90 [–]": summary["iterations_p90"],
            "iterations max [–]": summary["iterations_max"],
        }
    )


def _time_table(summary: pd.DataFrame) -> pd.DataFrame:
    ms = 1e3
    return pd.DataFrame(
        {
            "robot": summary["robot"],
            "method": summary["method_label"],
            "wall time median [ms]": ms * summary["wall_time_median_s"],
            f"shifted geometric mean [ms] (shift {ms * SGM_SHIFT_S:g} ms)": ms
            * summary["wall_time_shifted_geomean_s"],
            "geometric mean ÷ fastest [–]": summary["wall_time_geomean_vs_fastest"],
            "time per iteration median [µs]": 1e6 * summary["time_per_iter_median_s"],
        }
    )


ERROR_KINDS = {
    "pos_err_mm": ("position error", "mm"),
    "rot_err_deg": ("orientation error", "deg"),
    "energy_gap": ("energy gap", "energy unit"),
}


def _error_table(summary: pd.DataFrame) -> pd.DataFrame:
    shown = pd.DataFrame({"robot": summary["robot"], "method": summary["method_label"]})
    for column in summary.columns:
        for kind, (name, unit) in ERROR_KINDS.items():
            if column.startswith(f"{kind}_l") and column.endswith("_median"):
                level = column[len(kind) + 2 : -len("_median")]
                shown[f"level {level} {name} median [{unit}]"] = summary[column]
    return shown.dropna(axis=1, how="all")  # levels the family does not have


def _summary(section: Section, results: pd.DataFrame) -> Section:
    """Per family: success and iterations, time, and final errors (summary.csv's content)."""
    summary = summary_table(results)
    if summary.empty:
        return section.nodata("the CSV has no rows")
    coverage = coverage_matrix(results)
    if (coverage.iloc[:, 1:] != "–").to_numpy().sum() > 0:
        section.blocks.append(
            table_block(
                coverage,
                "Coverage: per method × family, the solves of problems the method can take "
                "out of all its solves (the rest are not_applicable rows, counted apart from "
                "failures; – = not run)",
                heading="Coverage",
            )
        )
    ran = summary[summary["solves"] > 0]  # groups of not_applicable rows only: in the coverage
    if ran.empty:
        return section.nodata("every row of the CSV is not_applicable (no solve was made)")
    for family, rows in _by_family(ran):
        heading = f"Family: {family}"
        section.blocks.append(
            table_block(
                _success_table(rows),
                f"Family {family}: success rate [%] with its 95 % Wilson interval, and "
                "iterations [–], per robot and method",
                heading=heading,
            )
        )
        section.blocks.append(
            table_block(
                _time_table(rows),
                f"Family {family}: wall time per solve [ms] and per iteration [µs], per robot "
                "and method (all solves, failures at their measured time)",
            )
        )
        errors = _error_table(rows)
        if errors.shape[1] > 2:
            section.blocks.append(
                table_block(
                    errors,
                    f"Family {family}: median final error per level (max over the level's "
                    "targets) [mm, deg] and median optimality gap [energy unit]",
                )
            )
    return section


def _profiles(section: Section, results: pd.DataFrame) -> Section:
    """Dolan–Moré performance profiles of wall time and iterations, per family."""
    for family, rows in _by_family(results):
        labels = _labels(rows)
        if len(labels) < 2:
            section.blocks.append(
                note_block(f"Family {family}: one method only; no profile.", f"Family: {family}")
            )
            continue
        curves, n_problems = {}, 0
        for metric, title in PROFILE_METRICS.items():
            ratios = performance_ratios(cost_matrix(rows, metric))
            n_problems = len(ratios)
            if n_problems:
                curves[title] = performance_profile(ratios, tau_grid(ratios))
        if not curves:
            section.blocks.append(
                note_block(f"Family {family}: no problem was run by every method.")
            )
            continue
        if not rows["verified"].any():
            section.blocks.append(
                note_block(
                    f"Family {family}: no verified solve by any method, so no profile "
                    "(every curve would be flat at 0).",
                    f"Family: {family}",
                )
            )
            continue
        styles = method_styles(results)
        caption = (
            f"Family {family}: fraction of its {n_problems} problems [–] solved within τ × the "
            "best method's wall time [s] (left) and iterations [–] (right), τ [–] log scale"
        )
        fig = figures.profiles(curves, styles, n_problems)
        section.blocks.append(figure_block(fig, caption, heading=f"Family: {family}"))
    if not section.blocks:
        return section.nodata("the CSV has no rows")
    return section


def _tolerance(section: Section, results: pd.DataFrame) -> Section:
    """Success rate against position and orientation tolerance of the highest level."""
    if "pos_err_mm_l0" not in results:
        return section.nodata("the CSV has no level-0 error columns")
    for family, rows in _by_family(results):
        labels = _labels(rows)
        by_label = {label: rows[rows["method_label"] == label] for label in labels}
        errors = {
            "level-0 position error tolerance τ [mm]": {
                label: g["pos_err_mm_l0"].to_numpy(dtype=float) for label, g in by_label.items()
            }
        }
        if (rows["rot_err_deg_l0"].fillna(0.0) > 0).any():
            errors["level-0 orientation error tolerance τ [deg]"] = {
                label: g["rot_err_deg_l0"].to_numpy(dtype=float) for label, g in by_label.items()
            }
        fig = figures.tolerance_curves(errors, method_styles(results))
        caption = (
            f"Family {family}: fraction of solves [–] whose level-0 position error [mm] "
            "(and orientation error [deg], right) is within the tolerance τ, log scale"
        )
        section.blocks.append(figure_block(fig, caption, heading=f"Family: {family}"))
    if not section.blocks:
        return section.nodata("the CSV has no rows")
    return section


def _gap_table(rows: pd.DataFrame, gap: str, ref: str) -> pd.DataFrame:
    records = []
    for (robot, label), group in rows.groupby(["robot", "method_label"], sort=False):
        values = group[gap].to_numpy(dtype=float)
        relative = values / group[ref].to_numpy(dtype=float)
        records.append(
            {
                "robot": robot,
                "method": label,
                "verified solves with V2*": len(values),
                "median V2 − V2* [energy unit]": float(np.median(values)),
                "p90 V2 − V2* [energy unit]": float(np.quantile(values, 0.9)),
                "max V2 − V2* [energy unit]": float(np.max(values)),
                "median (V2 − V2*)/V2* [–]": float(np.nanmedian(relative)),
                "min (V2 − V2*)/V2* [–]": float(np.nanmin(relative)),
                "negative gaps (reference defects)": (
                    int(group["negative_gap"].sum()) if "negative_gap" in group else 0
                ),
            }
        )
    return pd.DataFrame(records)


def _gap(section: Section, results: pd.DataFrame) -> Section:
    """Priority: the level-1 energy above its reference optimum on ``conflict`` problems."""
    gap, ref = f"energy_gap_l{GAP_LEVEL}", f"energy_ref_l{GAP_LEVEL}"
    rows = results[results["family"] == CONFLICT_FAMILY]
    if rows.empty:
        return section.nodata(f"no '{CONFLICT_FAMILY}' rows in the CSV")
    if gap not in rows or rows[gap].isna().all():
        return section.nodata(f"the '{CONFLICT_FAMILY}' rows carry no level-1 reference energy")
    rows = rows[rows["verified"] & rows[gap].notna()]
    if rows.empty:
        return section.nodata("no verified conflict solve has a level-1 reference energy")
    lengths = rows.groupby("robot")["length_unit"].first()
    units = {robot: f"lengths in {unit}" for robot, unit in lengths.items()}
    gaps = {
        robot: {
            label: g[gap].to_numpy(dtype=float)
            for label, g in group.groupby("method_label", sort=False)
        }
        for robot, group in rows.groupby("robot", sort=False)
    }
    section.blocks.append(
        figure_block(
            figures.gap_boxes(gaps, units, method_styles(results)),
            "Level-1 energy gap V2 − V2* [energy unit of the problem] per method and robot, "
            "verified conflict solves (symlog scale; 0 = the reference optimum)",
        )
    )
    section.blocks.append(
        table_block(
            _gap_table(rows, gap, ref),
            "Level-1 energy gap V2 − V2* per robot and method [energy unit of the problem], "
            "the median and smallest relative gap [–], and the solves below the best known V2*",
        )
    )
    section.blocks.append(
        note_block(
            "V2* is the best known level-1 energy: the lower of the SciPy reference solver's "
            "and every verified final configuration of the run polished by it (column "
            "energy_ref_source_l1 says which). A gap below minus the reference's slack is "
            "counted as a defect of the reference, not as a method beating the optimum: such "
            "a method meets level 0 only to the stopping tolerance (0.1 mm) and spends that "
            "freedom on level 1, which the reference, holding level 0 exactly, does not."
        )
    )
    return section


SUMMARY = SectionSpec(
    "summary",
    "Per-family summary",
    _summary,
    "Success = verified by the common evaluator. Iterations and times are over all solves, "
    "failures included at their measured values; not_applicable rows (no solve) are only "
    "counted.",
    all_rows=True,
)
PROFILES = SectionSpec(
    "profiles",
    "Performance profiles (Dolan–Moré)",
    _profiles,
    "Fraction of problems a method solves (verified) within τ times the best method's cost on "
    "that problem; a failure never counts. Higher and further left is better.",
)
TOLERANCE = SectionSpec(
    "tolerance",
    "Success rate vs tolerance",
    _tolerance,
    "From the final errors in the CSV: a solve counts at tolerance τ when every target of "
    "level 0 (the highest priority) is within τ (NaN errors never count).",
)
GAP = SectionSpec(
    "priority-gap",
    "Priority: level-1 (V2) optimality gap on conflict problems",
    _gap,
    "On conflict problems the levels cannot all be met; a prioritized solver should meet "
    "level 0 and then bring level 1 (the paper's V2) down to its constrained optimum V2*. "
    "Gap = V2 − V2* from the CSV; verified solves only.",
    families=(CONFLICT_FAMILY,),
)
