"""Report sections of the paper's experiment: Table 2, the alpha sweep, Figures 7-9.

Levels are numbered from 0 (the highest priority) everywhere in ikbench; here the paper's
notation is quoted as well: V1 is the energy of level 0, V2 that of level 1.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from ikbench.bench.report import figures
from ikbench.bench.report.blocks import Section, SectionSpec, figure_block, note_block, table_block
from ikbench.bench.report.paper_tables import (
    PAPER_TESTS,
    PUBLISHED_MULTIPLIER,
    alpha_sweep,
    format_iteration_frame,
    paper_rows,
    select_variant,
    table2,
    table2_compact,
)
from ikbench.bench.report.styles import method_styles

PAPER_FAMILY = "paper"
RULE_COLUMNS = [
    "stop_energy_tol",
    "stop_position_tol_mm",
    "stop_orientation_tol_deg",
    "stop_levels",
]


def paper_family(results: pd.DataFrame) -> pd.DataFrame:
    """Rows of the ``paper`` family."""
    return results[results["family"] == PAPER_FAMILY]


def _cap_text(rows: pd.DataFrame) -> str:
    caps = sorted({int(v) for v in rows["max_iter"].dropna()})
    return "/".join(str(c) for c in caps) or "?"


def energy_unit(rows: pd.DataFrame) -> str:
    """Energy unit of rows on one length unit: length unit squared (unit spring constants)."""
    units = sorted(set(rows["length_unit"].astype(str)))
    return f"{units[0]}²" if len(units) == 1 else "energy unit"


def rule_text(rows: pd.DataFrame) -> str:
    """The stopping rule(s) of ``rows`` in the paper's notation, e.g. ``V1 < 0.1``."""
    texts = []
    for energy, position, orientation, levels in rows[RULE_COLUMNS].drop_duplicates().values:
        energies = ", ".join(f"V{level + 1}" for level in levels)
        parts = [f"{energies} < {energy:g}"] if np.isfinite(energy) else []
        if np.isfinite(position):
            parts.append(f"position error ≤ {position:g} mm")
        if np.isfinite(orientation):
            parts.append(f"orientation error ≤ {orientation:g}°")
        texts.append(" and ".join(parts))
    return " / ".join(texts) or "the stopping rule"


def energy_threshold(row: pd.Series, level: int = 0) -> float | None:
    """The energy tolerance the row's stopping rule puts on ``level``, if any."""
    tol = float(row["stop_energy_tol"])
    return tol if np.isfinite(tol) and level in row["stop_levels"] else None


def _table2(section: Section, results: pd.DataFrame) -> Section:
    rows = paper_rows(results)
    if rows.empty:
        return section.nodata("no paper/test1-4 rows in the CSV (run the 'paper' suite)")
    caption = (
        f"Table 2: iterations until {rule_text(rows)} [–] for the proposed method "
        "(spring_zeta) and the conventional multiplier method at each α; paper = published, "
        f"ours = this run, diff = ours − paper (one row per method, one cell per test); "
        f"n/c = not converged within the cap "
        f"({_cap_text(rows)} iterations); '-' = no published number"
    )
    section.blocks.append(table_block(table2_compact(table2(results)), caption, index=True))
    lost = [a for a, v in PUBLISHED_MULTIPLIER.items() if np.isnan(v["test1"])]
    section.blocks.append(
        note_block(
            "Variants: default parameters except α. The paper's per-test values for "
            + ", ".join(f"α = {a:g} (average {PUBLISHED_MULTIPLIER[a]['average']:g})" for a in lost)
            + " are lost in its text extraction; only their average is known."
        )
    )
    return section


def _alpha(section: Section, results: pd.DataFrame) -> Section:
    rows = paper_rows(results)
    if rows.empty or not (rows["method"] == "multiplier").any():
        return section.nodata("no multiplier rows on paper/test1-4 in the CSV")
    sweep = alpha_sweep(results)
    per_test = sweep.loc[[t for t in PAPER_TESTS if t in sweep.index]]
    per_test.columns = [float(str(c).split("=", 1)[1]) for c in per_test.columns]
    caps = {t: float(rows.loc[rows["test"] == t, "max_iter"].max()) for t in per_test.index}
    proposed = table2(results)[("proposed", "ours")].to_dict()
    rule = rule_text(rows)
    fig = figures.alpha_iterations(per_test, caps, proposed, PUBLISHED_MULTIPLIER, rule)
    section.blocks.append(
        figure_block(
            fig,
            f"Multiplier iterations until {rule} [–, log scale] against α [–] per test; "
            f"× = not converged, drawn at the cap ({_cap_text(rows)}); ○ = published (Table 2); "
            "dotted = proposed method (ours)",
        )
    )
    shown = format_iteration_frame(sweep)
    caption = f"Multiplier iterations until {rule} [–] per test and α; n/c = not converged"
    section.blocks.append(table_block(shown, caption, index=True))
    return section


def _traces(rows: pd.DataFrame) -> dict[str, list[np.ndarray]]:
    columns = sorted(c for c in rows.columns if re.fullmatch(r"trace_energy_l\d+", str(c)))
    out = {}
    for _, row in rows.iterrows():
        levels = [row[c] for c in columns]
        if levels and levels[0].size:
            out[str(row["method_label"])] = levels
    return out


def _convergence(section: Section, results: pd.DataFrame) -> Section:
    rows = paper_family(results)
    if rows.empty or "trace_energy_l0" not in rows:
        return section.nodata("no per-iteration energy traces of paper problems in the CSV")
    styles = method_styles(results)
    for problem_id, group in _one_multiplier_variant(rows).groupby("problem_id", sort=False):
        traces = _traces(group)
        if not traces:
            continue
        threshold = energy_threshold(group.iloc[0])
        unit = energy_unit(group)
        fig = figures.convergence(traces, styles, threshold, unit)
        caption = (
            f"{problem_id}: spring energies V1 (level 0) and V2 (level 1) [{unit}, log] against "
            "iteration k [–, log beyond 10], one line per method (the multiplier at its "
            "default α; the α sweep is in its own section)"
            + (f"; dashed: stopping threshold V1 = {threshold:g}" if threshold else "")
        )
        section.blocks.append(figure_block(fig, caption, heading=str(problem_id)))
    if not section.blocks:
        return section.nodata("the paper rows hold no per-iteration energy traces")
    return section


def posture(row: pd.Series, which: str = "final") -> figures.Posture | None:
    """The row's posture at q0 (``which="q0"``) or at the final q, as recorded by the run;
    None when the row holds none."""
    points = row.get(f"posture_{which}_mm")
    parents = row.get("posture_parents")
    if not isinstance(points, np.ndarray) or not points.size or not isinstance(parents, np.ndarray):
        return None
    n = int(row["n_targets"])
    targets = [row.get(f"t{i}_target_mm") for i in range(n)]
    return figures.Posture(
        points_mm=points.reshape(-1, 3),
        parents=parents,
        targets_mm=np.array(
            [t if t is not None and t.shape == (3,) else [np.nan] * 3 for t in targets]
        ),
        target_levels=np.array([int(row[f"t{i}_level"]) for i in range(n)], dtype=int),
    )


SINGULAR_COLUMNS = {
    "method_label": "method",
    "status": "status",
    "iterations": "iterations",
    "energy_l0": "V1 [mm²]",
    "energy_ref_l0": "V1* [mm²]",
    "pos_err_mm_l0": "target 1 position error [mm]",
    "rot_err_deg_l0": "target 1 orientation error [deg]",
}


def _singular_table(rows: pd.DataFrame) -> pd.DataFrame:
    shown = rows[list(SINGULAR_COLUMNS)].rename(columns=SINGULAR_COLUMNS)
    shown.insert(5, "V1/V1* [–]", rows["energy_l0"] / rows["energy_ref_l0"])
    return shown


def _target_legend(group: pd.DataFrame) -> str:
    row = group.iloc[0]
    parts = []
    for i, marker in zip(range(int(row["n_targets"])), figures.TARGET_MARKERS, strict=False):
        glyph = figures.MARKER_GLYPHS[marker]
        parts.append(
            f"{glyph} target {i + 1} (level {int(row[f't{i}_level'])}, frame {row[f't{i}_frame']})"
        )
    return "; ".join(parts)


def _one_multiplier_variant(rows: pd.DataFrame) -> pd.DataFrame:
    """Drop multiplier rows whose alpha is not the default (the sweep has its own section)."""
    default = select_variant(rows, "multiplier")
    others = rows[(rows["method"] == "multiplier") & ~rows.index.isin(default.index)]
    return rows.drop(index=others.index) if not default.empty else rows


def _postures(section: Section, results: pd.DataFrame) -> Section:
    rows = paper_family(results)
    if rows.empty:
        return section.nodata("no paper rows in the CSV")
    styles = method_styles(results)
    rows = _one_multiplier_variant(rows)
    for problem_id, group in rows.groupby("problem_id", sort=False):
        found = {str(r["method_label"]): posture(r) for _, r in group.iterrows()}
        poses = {label: pose for label, pose in found.items() if pose is not None}
        if not poses:
            continue
        fig = figures.postures(poses, styles, initial=posture(group.iloc[0], "q0"))
        caption = (
            f"{problem_id}: final posture (joint origins and target frames at q_final_rad) in "
            f"the world x–z plane [mm], one panel per method; {_target_legend(group)}"
            "; filled = desired, hollow = where the frame ended; grey = initial posture q0"
            "; the multiplier method at its default α only (the paper's Figure 8)"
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
        return section.nodata("no paper row holds a recorded posture")
    return section


TABLE2 = SectionSpec(
    "table2",
    "Paper Table 2: iterations to convergence, published vs ours",
    _table2,
    families=(PAPER_FAMILY,),
)
ALPHA = SectionSpec(
    "alpha",
    "Multiplier method: iterations vs α (robustness)",
    _alpha,
    "The paper reports that the conventional method's convergence depends on α and that it "
    "diverges for α > 0.9, while the proposed method has no such parameter.",
    families=(PAPER_FAMILY,),
)
CONVERGENCE = SectionSpec(
    "convergence",
    "Paper tests: convergence of V1 and V2 (Figures 7–8)",
    _convergence,
    families=(PAPER_FAMILY,),
)
POSTURES = SectionSpec(
    "postures",
    "Paper tests: final postures of paper9 (Figures 7–9)",
    _postures,
    families=(PAPER_FAMILY,),
)
