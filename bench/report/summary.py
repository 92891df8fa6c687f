"""``summary.csv``: one row per method variant x family x robot, computed from results.csv."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from ikbench.bench.report.applicable import NOT_APPLICABLE, applicable
from ikbench.bench.report.stats import rate

SGM_SHIFT_S = 1e-3  # shift of the shifted geometric mean of wall time, in seconds (1 ms)
GROUP_KEYS = ("family", "robot", "method", "method_label")
NO_FAMILY = "(no family)"  # the family of a problem file's problem that names none


def with_family_labels(results: pd.DataFrame) -> pd.DataFrame:
    """``results`` with every empty family (a problem file's problem that names none)
    written as :data:`NO_FAMILY`, so that every table of the report names it alike (the
    verdict showed an empty cell); the frame itself when no family is empty."""
    if "family" not in results.columns:
        return results
    family = results["family"]
    unnamed = family.isna() | (family.astype(str).str.strip() == "")
    if not unnamed.any():
        return results
    labelled = results.copy()
    labelled["family"] = labelled["family"].astype(object)
    labelled.loc[unnamed, "family"] = NO_FAMILY
    return labelled


def level_indices(frame: pd.DataFrame, prefix: str = "pos_err_mm_l") -> list[int]:
    """Levels L for which ``{prefix}{L}`` is a column of ``frame``, ascending."""
    pattern = re.compile(rf"^{re.escape(prefix)}(\d+)$")
    found = (pattern.match(str(column)) for column in frame.columns)
    return sorted(int(m.group(1)) for m in found if m)


def shifted_geometric_mean(values: np.ndarray, shift: float) -> float:
    """``exp(mean(log(v + shift))) - shift``, in the unit of ``values`` and ``shift``.

    Args:
        values: Non-negative samples; NaNs are ignored.
        shift: Positive shift, same unit as ``values``. It damps the weight of tiny values.

    Returns:
        The shifted geometric mean, NaN when no finite sample is left.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def coverage_matrix(results: pd.DataFrame) -> pd.DataFrame:
    """Which families each method variant can take: one row per method variant, one column
    per family, each cell "taken / solves" (solves that were not ``not_applicable`` out of
    all of the variant's solves of the family; "–" where it has none), in first-seen order.

    Args:
        results: Typed rows of results.csv (:func:`ikbench.bench.results.read_results`).
    """
    if results.empty:
        return pd.DataFrame()
    family = with_family_labels(results)["family"].astype(str)
    frame = pd.DataFrame(
        {
            "method": results["method_label"].astype(str),
            "family": family,
            "taken": results["status"] != NOT_APPLICABLE,
        }
    )
    counts = frame.groupby(["method", "family"], sort=False)["taken"].agg(["sum", "size"])
    cells = {key: f"{int(row['sum'])} / {int(row['size'])}" for key, row in counts.iterrows()}
    methods = list(dict.fromkeys(frame["method"]))
    families = list(dict.fromkeys(frame["family"]))
    table = pd.DataFrame(
        [[cells.get((m, f), "–") for f in families] for m in methods], columns=families
    )
    table.insert(0, "method", methods)
    return table


def _group_row(all_rows: pd.DataFrame, levels: list[int]) -> dict[str, float | int | str]:
    """Statistics of one method x family x robot group, over the problems it can take."""
    rows = applicable(all_rows)
    iterations = rows["iterations"].astype(float)
    success = rate(rows["verified"])
    wall = rows["wall_time_s"].astype(float)
    out: dict[str, float | int | str] = {
        "problems": int(all_rows["problem_id"].nunique()),
        "solves": len(rows),
        "not_applicable": len(all_rows) - len(rows),
        "success_rate": success.value,
        "success_rate_ci95_low": success.low,
        "success_rate_ci95_high": success.high,
        "iterations_median": float(iterations.median()),
        "iterations_p90": float(iterations.quantile(0.9)),
        "iterations_max": float(iterations.max()),
        "wall_time_median_s": float(wall.median()),
        "wall_time_shifted_geomean_s": shifted_geometric_mean(wall.to_numpy(), SGM_SHIFT_S),
        "geomean_shift_s": SGM_SHIFT_S,
        "time_per_iter_median_s": float(rows["time_per_iter_s"].astype(float).median()),
    }
    for level in levels:
        out[f"pos_err_mm_l{level}_median"] = float(rows[f"pos_err_mm_l{level}"].median())
        out[f"rot_err_deg_l{level}_median"] = float(rows[f"rot_err_deg_l{level}"].median())
        gap = f"energy_gap_l{level}"
        if gap in rows and rows[gap].notna().any():
            out[f"{gap}_median"] = float(rows[gap].median())
    return out


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per method variant x family x robot statistics of a results frame.

    Success is the ``verified`` column (the common evaluator). Iteration and time statistics
    are over all solves of the group, failed ones included at their measured values (a
    solve stopped by the cap counts with its cap and the time it took). The ratio to the
    fastest compares ``wall_time_shifted_geomean_s`` with the smallest one among the variants
    of the same family and robot.

    Args:
        results: Typed rows of results.csv (:func:`ikbench.bench.results.read_results`).

    Returns:
        One row per group, in first-seen order of the results.
    """
    if results.empty:
        return pd.DataFrame()
    levels = level_indices(results)
    records = []
    for keys, rows in results.groupby(list(GROUP_KEYS), sort=False, dropna=False):
        records.append({**dict(zip(GROUP_KEYS, keys, strict=True)), **_group_row(rows, levels)})
    table = pd.DataFrame(records)
    best = table.groupby(["family", "robot"], sort=False, dropna=False)[
        "wall_time_shifted_geomean_s"
    ].transform("min")
    position = table.columns.get_loc("geomean_shift_s") + 1
    table.insert(
        position, "wall_time_geomean_vs_fastest", table["wall_time_shifted_geomean_s"] / best
    )
    return table


def write_summary(results: pd.DataFrame, out_dir: Path) -> Path:
    """Write ``summary.csv`` of ``results`` into ``out_dir``; returns its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "summary.csv"
    summary_table(results).to_csv(path, index=False)
    return path
