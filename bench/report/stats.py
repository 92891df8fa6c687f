"""Intervals and paired tests for the report's statements (statsmodels, scipy).

A success rate is always shown with its n and a 95 % Wilson score interval. A statement
that one method beats another on the same problems is made only when a paired test
supports it at level 0.05: McNemar's exact test for success (the discordant problems), the
Wilcoxon signed-rank test for time (problems both solved).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pandas as pd
from scipy.stats import wilcoxon
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.proportion import proportion_confint

ALPHA = 0.05


class Rate(NamedTuple):
    """A success rate with its 95 % Wilson interval (fractions, 0-1)."""

    successes: int
    n: int
    low: float
    high: float

    @property
    def value(self) -> float:
        """successes / n (NaN for n = 0)."""
        return self.successes / self.n if self.n else math.nan

    def text(self) -> str:
        """e.g. ``85.0 % [78.1, 90.3] (n = 120)``."""
        if not self.n:
            return "– (n = 0)"
        return (
            f"{100 * self.value:.1f} % [{100 * self.low:.1f}, {100 * self.high:.1f}] (n = {self.n})"
        )


def rate(successes: pd.Series | np.ndarray) -> Rate:
    """The rate of ``successes`` (booleans) with its Wilson interval."""
    values = np.asarray(successes, dtype=bool)
    k, n = int(values.sum()), int(values.size)
    if not n:
        return Rate(0, 0, math.nan, math.nan)
    low, high = proportion_confint(k, n, alpha=ALPHA, method="wilson")
    return Rate(k, n, float(low), float(high))


def mcnemar_p(a: np.ndarray, b: np.ndarray) -> float:
    """Exact McNemar p-value of paired successes ``a`` and ``b`` (same problems)."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    table = [[int(np.sum(a & b)), int(np.sum(a & ~b))], [int(np.sum(~a & b)), int(np.sum(~a & ~b))]]
    if table[0][1] + table[1][0] == 0:
        return 1.0
    return float(mcnemar(table, exact=True).pvalue)


def wilcoxon_p(a: np.ndarray, b: np.ndarray) -> float:
    """Wilcoxon signed-rank p-value of paired samples ``a`` and ``b`` (1 when all equal)."""
    differences = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if differences.size == 0 or np.all(differences == 0):
        return 1.0
    return float(wilcoxon(a, b).pvalue)


class PairedComparison(NamedTuple):
    """Two methods on the same problems: success (McNemar) and time (Wilcoxon).

    Attributes:
        a: First method label.
        b: Second method label.
        n: Problems both ran.
        a_only: Problems only ``a`` solved.
        b_only: Problems only ``b`` solved.
        success_p: Exact McNemar p-value of the success difference.
        both: Problems both solved.
        time_ratio: Median of ``a``'s time over ``b``'s on the problems both solved.
        time_p: Wilcoxon signed-rank p-value of the time difference on those problems.
    """

    a: str
    b: str
    n: int
    a_only: int
    b_only: int
    success_p: float
    both: int
    time_ratio: float
    time_p: float

    def statements(self) -> list[str]:
        """What the data support at level ``ALPHA``; nothing when no test does."""
        said = []
        if self.success_p < ALPHA:
            more, fewer = (self.a, self.b) if self.a_only > self.b_only else (self.b, self.a)
            said.append(f"{more} solves more than {fewer} (McNemar p = {self.success_p:.2g})")
        if self.time_p < ALPHA and np.isfinite(self.time_ratio) and self.time_ratio != 1:
            fast, slow = (self.a, self.b) if self.time_ratio < 1 else (self.b, self.a)
            factor = self.time_ratio if self.time_ratio > 1 else 1 / self.time_ratio
            said.append(
                f"{fast} is faster than {slow} on problems both solve (median ratio "
                f"{factor:.2g}, Wilcoxon p = {self.time_p:.2g})"
            )
        return said


def paired_comparison(
    rows: pd.DataFrame, a: str, b: str, success: str = "verified", time: str = "wall_time_s"
) -> PairedComparison:
    """Compare methods ``a`` and ``b`` (``method_label``) on the problems both ran."""
    by = {
        label: rows[rows["method_label"] == label]
        .drop_duplicates("problem_id")
        .set_index("problem_id")
        for label in (a, b)
    }
    common = by[a].index.intersection(by[b].index)
    sa = by[a].loc[common, success].to_numpy(dtype=bool)
    sb = by[b].loc[common, success].to_numpy(dtype=bool)
    both = sa & sb
    ta = by[a].loc[common, time].to_numpy(dtype=float)[both]
    tb = by[b].loc[common, time].to_numpy(dtype=float)[both]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = float(np.median(ta / tb)) if both.any() else math.nan
    return PairedComparison(
        a,
        b,
        int(common.size),
        int(np.sum(sa & ~sb)),
        int(np.sum(~sa & sb)),
        mcnemar_p(sa, sb),
        int(both.sum()),
        ratio,
        wilcoxon_p(ta, tb),
    )
