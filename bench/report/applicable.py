"""The one filter of ``not_applicable`` rows: a method that cannot take a problem (two
frames for a single-pose solver, say) gets a row without a solve, judged at q0. No result
table, figure or console table shows such a row as if it had run; the per-family summary
counts them, and the tables that leave them out say which methods they were."""

from __future__ import annotations

import pandas as pd

NOT_APPLICABLE = "not_applicable"
NAMED_AT_MOST = 4  # methods named in a note; the rest are counted


def applicable(rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` without the ``not_applicable`` ones (unchanged without a status column)."""
    if "status" not in rows:
        return rows
    return rows[rows["status"].astype(str) != NOT_APPLICABLE]


def not_applicable(rows: pd.DataFrame) -> pd.DataFrame:
    """The ``not_applicable`` rows of ``rows``."""
    if "status" not in rows:
        return rows.iloc[:0]
    return rows[rows["status"].astype(str) == NOT_APPLICABLE]


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}" + ("" if count == 1 else "s")


def not_applicable_note(rows: pd.DataFrame) -> str:
    """``not applicable (no solve; left out): rtb_lm, rtb_nr, … (6 methods, 12 rows)``
    for the ``not_applicable`` rows of ``rows``; ``""`` when there are none."""
    left_out = not_applicable(rows)
    if left_out.empty:
        return ""
    labels = list(dict.fromkeys(left_out["method_label"].astype(str)))
    named = ", ".join(labels[:NAMED_AT_MOST]) + (", …" if len(labels) > NAMED_AT_MOST else "")
    count = f"{_plural(len(labels), 'method')}, {_plural(len(left_out), 'row')}"
    return f"not applicable (no solve; left out): {named} ({count})"
