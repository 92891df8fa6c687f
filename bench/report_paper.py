"""Report sections of the paper family: Table 2, the alpha sweep, Figures 7-9."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from bench import plots
from bench.postures import posture
from bench.report_blocks import Section, figure_block, note_block, table_block
from bench.rows import parse_vector
from bench.table2 import (
    PAPER_TESTS,
    PUBLISHED_MULTIPLIER,
    alpha_sweep,
    format_iterations,
    paper_rows,
    select_variant,
    table2,
    table2_cells,
)


def paper_family(results: pd.DataFrame) -> pd.DataFrame:
    """Rows of the ``paper`` family."""
    return results[results["family"] == "paper"]


def _cap_text(rows: pd.DataFrame) -> str:
    caps = sorted({int(v) for v in rows["max_iter"].dropna()})
    return "/".join(str(c) for c in caps) or "?"


def energy_unit(rows: pd.DataFrame) -> str:
    """Energy unit of rows on one length unit: length unit squared (unit spring constants)."""
    units = sorted(set(rows["length_unit"].astype(str)))
    return f"{units[0]}²" if len(units) == 1 else "energy unit"


def energy_threshold(rule: str, level: int = 0) -> float | None:
    """The energy tolerance of ``level`` in a stopping-rule string such as ``V[0]<0.1``."""
    match = re.search(r"V\[([\d,]+)\]<([0-9.eE+-]+)", str(rule))
    if not match or str(level) not in match.group(1).split(","):
        return None
    return float(match.group(2))


def table2_section(results: pd.DataFrame) -> Section:
    """The paper's Table 2 beside our iterations, with the difference."""
    section = Section("table2", "Paper Table 2: iterations to convergence, published vs ours")
    rows = paper_rows(results)
    if rows.empty:
        return section.nodata("no paper/test1-4 rows in the CSV (run the 'paper' suite)")
    caption = (
        "Table 2: iterations until V1 < 0.1 [–] for the proposed method (spring_zeta) and the "
        "conventional multiplier method at each α; paper = published, ours = this run, "
        f"diff = ours − paper; n/c = not converged within the cap ({_cap_text(rows)} "
        "iterations); '-' = no published number"
    )
    section.blocks.append(table_block(table2_cells(table2(results)), caption, index=True))
    section.blocks.append(
        note_block(
            "Variants: default parameters except α. The paper's per-test values for α = 0.7 "
            "are lost in its text extraction; only their average (83.5) is known."
        )
    )
    return section


def alpha_section(results: pd.DataFrame) -> Section:
    """Multiplier iterations against alpha: the paper's robustness claim."""
    section = Section(
        "alpha",
        "Multiplier method: iterations vs α (robustness)",
        "The paper reports that the conventional method's convergence depends on α and "
        "that it diverges for α > 0.9, while the proposed method has no such parameter.",
    )
    rows = paper_rows(results)
    if rows.empty or not (rows["method"] == "multiplier").any():
        return section.nodata("no multiplier rows on paper/test1-4 in the CSV")
    sweep = alpha_sweep(results)
    per_test = sweep.loc[[t for t in PAPER_TESTS if t in sweep.index]]
    per_test.columns = [float(str(c).split("=", 1)[1]) for c in per_test.columns]
    caps = {t: float(rows.loc[rows["test"] == t, "max_iter"].max()) for t in per_test.index}
    proposed = table2(results)[("proposed", "ours")].to_dict()
    fig = plots.alpha_iterations(per_test, caps, proposed, PUBLISHED_MULTIPLIER)
    section.blocks.append(
        figure_block(
            fig,
            "Multiplier iterations until V1 < 0.1 [–, log scale] against α [–] per test; "
            f"× = not converged, drawn at the cap ({_cap_text(rows)}); ○ = published (Table 2); "
            "dotted = proposed method (ours)",
        )
    )
    shown = sweep.map(format_iterations)
    caption = "Multiplier iterations until V1 < 0.1 [–] per test and α; n/c = not converged"
    section.blocks.append(table_block(shown, caption, index=True))
    return section


def _traces(rows: pd.DataFrame) -> dict[str, list[np.ndarray]]:
    columns = sorted(c for c in rows.columns if re.fullmatch(r"trace_energy_l\d+", str(c)))
    out = {}
    for _, row in rows.iterrows():
        levels = [parse_vector(row[c]) for c in columns]
        if levels and levels[0].size:
            out[str(row["method_label"])] = levels
    return out


def convergence_section(results: pd.DataFrame) -> Section:
    """V1 and V2 against iteration per paper test and method (Figures 7-8)."""
    section = Section("convergence", "Paper tests: convergence of V1 and V2 (Figures 7–8)")
    rows = paper_family(results)
    if rows.empty or "trace_energy_l0" not in rows:
        return section.nodata("no per-iteration energy traces of paper problems in the CSV")
    colors = plots.method_colors(list(dict.fromkeys(results["method_label"].astype(str))))
    for problem_id, group in rows.groupby("problem_id", sort=False):
        traces = _traces(group)
        if not traces:
            continue
        threshold = energy_threshold(group["stopping_rule"].iloc[0])
        unit = energy_unit(group)
        fig = plots.convergence(traces, colors, threshold, unit)
        caption = (
            f"{problem_id}: spring energies V1 (level 0) and V2 (level 1) [{unit}, log] against "
            "iteration k [–, log beyond 10], one line per method"
            + (f"; dashed: stopping threshold V1 = {threshold:g}" if threshold else "")
        )
        section.blocks.append(figure_block(fig, caption, heading=str(problem_id)))
    if not section.blocks:
        return section.nodata("the paper rows hold no per-iteration energy traces")
    return section


def _singular_table(rows: pd.DataFrame) -> pd.DataFrame:
    shown = rows[
        [
            "method_label",
            "status",
            "iterations",
            "energy_l0",
            "energy_ref_l0",
            "pos_err_mm_l0",
            "rot_err_deg_l0",
        ]
    ].copy()
    shown.insert(5, "V1/V1* [–]", shown["energy_l0"] / shown["energy_ref_l0"])
    return shown.rename(
        columns={
            "method_label": "method",
            "energy_l0": "V1 [mm²]",
            "energy_ref_l0": "V1* [mm²]",
            "pos_err_mm_l0": "target 1 position error [mm]",
            "rot_err_deg_l0": "target 1 orientation error [deg]",
        }
    )


def _target_legend(group: pd.DataFrame) -> str:
    row = group.iloc[0]
    parts = []
    for i, marker in zip(range(int(row["n_targets"])), plots.TARGET_MARKERS, strict=False):
        glyph = plots.MARKER_GLYPHS[marker]
        parts.append(
            f"{glyph} target {i + 1} (level {int(row[f't{i}_level'])}, frame {row[f't{i}_frame']})"
        )
    return "; ".join(parts)


def _one_multiplier_variant(rows: pd.DataFrame) -> pd.DataFrame:
    """Drop multiplier rows whose alpha is not the default (the sweep has its own section)."""
    default = select_variant(rows, "multiplier")
    others = rows[(rows["method"] == "multiplier") & ~rows.index.isin(default.index)]
    return rows.drop(index=others.index) if not default.empty else rows


def postures_section(results: pd.DataFrame) -> Section:
    """Final paper9 postures in the x–z plane per paper test and method (Figures 7-9)."""
    section = Section("postures", "Paper tests: final postures of paper9 (Figures 7–9)")
    rows = paper_family(results)
    if rows.empty:
        return section.nodata("no paper rows in the CSV")
    colors = plots.method_colors(list(dict.fromkeys(results["method_label"].astype(str))))
    has_targets = "t0_target_mm" in rows
    rows = _one_multiplier_variant(rows)
    for problem_id, group in rows.groupby("problem_id", sort=False):
        poses = {str(r["method_label"]): posture(r) for _, r in group.iterrows()}
        poses = {label: pose for label, pose in poses.items() if pose is not None}
        if not poses:
            continue
        initial = posture(group.iloc[0], "q0_rad") if "q0_rad" in group else None
        fig = plots.postures(poses, colors, initial=initial)
        caption = (
            f"{problem_id}: final posture (FK of q_final_rad) in the world x–z plane [mm], one "
            f"panel per method; {_target_legend(group)}"
            + ("" if has_targets else " (target positions not in this CSV)")
            + "; filled = desired, hollow = where the frame ended; grey = initial posture q0"
            + "; the multiplier method at its default α only (the paper's Figure 8)"
        )
        section.blocks.append(figure_block(fig, caption, heading=str(problem_id)))
    singular = rows[rows["problem_id"] == "paper/singular"]
    if not singular.empty and singular["energy_ref_l0"].notna().any():
        section.blocks.append(
            table_block(
                _singular_table(singular),
                "paper/singular (Eq. 42–43, Figure 9): final V1 against its true minimum "
                "V1* [mm²], and the final target-1 errors [mm, deg]",
                heading="paper/singular: V1 against its minimum",
            )
        )
    if not section.blocks:
        return section.nodata("no paper row holds a configuration of a built-in robot")
    return section
