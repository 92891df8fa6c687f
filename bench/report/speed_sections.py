"""Speed: each method's time per iteration against the Pinocchio floor measured in the same
run and process (``floor_time_per_iter_s``: FK, joint Jacobians and the target frames'
Jacobians for the same robot), per family; and per solve, against the fastest method."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ikbench.bench.report.blocks import Section, SectionSpec, note_block, table_block

MIN_ITERATIONS = 100  # in shorter solves the set-up (building the stack) weighs too much


def _ratios(rows: pd.DataFrame) -> pd.Series:
    usable = rows[(rows["iterations"] >= MIN_ITERATIONS) & (rows["floor_time_per_iter_s"] > 0)]
    return usable["time_per_iter_s"] / usable["floor_time_per_iter_s"]


def floor_table(results: pd.DataFrame) -> pd.DataFrame:
    """Median (time per iteration ÷ floor) per method label and family, and over all."""
    records = []
    families = list(dict.fromkeys(results["family"]))
    for label, rows in results.groupby("method_label", sort=False):
        record: dict[str, object] = {"method": label}
        for family in families:
            ratios = _ratios(rows[rows["family"] == family])
            record[f"{family} [×]"] = float(ratios.median()) if len(ratios) else np.nan
        ratios = _ratios(rows)
        record["all families [×]"] = float(ratios.median()) if len(ratios) else np.nan
        usable = rows[rows["iterations"] >= MIN_ITERATIONS]
        record["time per iteration median [µs]"] = 1e6 * float(usable["time_per_iter_s"].median())
        records.append(record)
    return pd.DataFrame(records)


def _speed(section: Section, results: pd.DataFrame) -> Section:
    if "floor_time_per_iter_s" not in results or results["floor_time_per_iter_s"].isna().all():
        return section.nodata("the rows carry no floor_time_per_iter_s (an older results file)")
    table = floor_table(results)
    section.blocks.append(
        table_block(
            table,
            "Median time per iteration ÷ the Pinocchio floor [×] per method and family (solves "
            f"of at least {MIN_ITERATIONS} iterations), and the median time per iteration [µs]",
        )
    )
    floors = results.groupby("robot", sort=False)["floor_time_per_iter_s"].median() * 1e6
    shown = pd.DataFrame({"robot": floors.index, "floor median [µs]": floors.to_numpy()})
    section.blocks.append(
        table_block(shown, "The floor per robot [µs]: one FK + Jacobian pass, this run's machine")
    )
    section.blocks.append(
        note_block(
            "The floor is measured in each worker process, once per robot and target frames, "
            "beside the solves it divides; methods that iterate inside a library (own loop) "
            "count their own iterations."
        )
    )
    return section


SPEED = SectionSpec(
    "speed",
    "Speed: time per iteration against the Pinocchio floor",
    _speed,
    "What a method costs per iteration beyond Pinocchio's own forward kinematics and "
    "Jacobians for the same q, measured in the same run.",
)
