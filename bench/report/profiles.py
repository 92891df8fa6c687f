"""Dolan–Moré performance profiles (Dolan & Moré, Math. Program. 91, 2002).

For problem p and method s with cost t_ps (wall time or iterations of a verified solve, +inf
for a failure), the ratio is r_ps = t_ps / min_s t_ps and the profile rho_s(tau) is the
fraction of problems with r_ps <= tau.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ikbench.bench.report.applicable import applicable

PROFILE_METRICS = {
    "wall_time_s": "wall time",
    "iterations": "iterations",
}


def cost_matrix(results: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Costs per problem (rows) and method variant (columns); +inf where not verified.

    Only problems on which every method variant of ``results`` ran are kept, so that all
    profiles share one problem set. Iteration counts are floored at 1 so that ratios exist.

    Args:
        results: Rows of results.csv (one family, typically).
        metric: ``wall_time_s`` (s) or ``iterations``.
    """
    results = applicable(results)
    cost = results[metric].astype(float).to_numpy()
    if metric == "iterations":
        cost = np.maximum(cost, 1.0)
    cost = np.where(results["verified"].to_numpy(dtype=bool), cost, np.inf)
    frame = pd.DataFrame(
        {"problem_id": results["problem_id"], "method": results["method_label"], "cost": cost}
    )
    labels = list(dict.fromkeys(frame["method"]))
    table = frame.pivot_table(index="problem_id", columns="method", values="cost", aggfunc="min")
    return table[labels].dropna(axis=0, how="any")


def performance_ratios(costs: pd.DataFrame) -> pd.DataFrame:
    """r_ps = t_ps / min_s t_ps; +inf for failures and for problems no method solved."""
    values = costs.to_numpy(dtype=float)
    best = values.min(axis=1, initial=np.inf, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = np.where(np.isfinite(best) & np.isfinite(values), values / best, np.inf)
    return pd.DataFrame(ratios, index=costs.index, columns=costs.columns)


def tau_grid(ratios: pd.DataFrame, points: int = 200) -> np.ndarray:
    """Log-spaced tau from 1 to just past the largest finite ratio."""
    finite = ratios.to_numpy()[np.isfinite(ratios.to_numpy())]
    top = max(float(finite.max()) if finite.size else 1.0, 1.0) * 1.2
    return np.unique(np.concatenate([[1.0], np.geomspace(1.0, max(top, 2.0), points)]))


def performance_profile(ratios: pd.DataFrame, taus: np.ndarray) -> pd.DataFrame:
    """rho_s(tau): fraction of problems with r_ps <= tau (index tau, one column per method)."""
    values = ratios.to_numpy()
    data = {
        method: [(values[:, j] <= tau).mean() for tau in taus]
        for j, method in enumerate(ratios.columns)
    }
    return pd.DataFrame(data, index=pd.Index(taus, name="tau"))
