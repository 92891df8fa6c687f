"""The paper's figures: multiplier iterations against alpha, and energies per iteration."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ikbench.bench.report.figures.axes import legend_right, line_marks, log_axis
from ikbench.bench.report.figures.svg import figure
from ikbench.bench.report.styles import MethodStyle


def alpha_iterations(
    sweep: pd.DataFrame,
    caps: Mapping[str, float],
    proposed: Mapping[str, float],
    published: Mapping[float, Mapping[str, float]],
    rule: str,
) -> Figure:
    """Multiplier iterations vs alpha per test; non-converged solves drawn at the cap.

    Args:
        sweep: Iterations, index test names, columns alpha values (NaN = not converged).
        caps: Iteration cap per test.
        proposed: Iterations of the proposed method per test (NaN = not converged).
        published: The paper's multiplier iterations, ``{alpha: {test: iterations}}``.
        rule: The stopping rule, for the axis label.
    """
    fig = figure(8.5, 3.6, right=0.7)
    ax = fig.add_subplot()
    colors = list(mpl.color_sequences["tab10"])
    alphas = np.array(sweep.columns, dtype=float)
    for color, test in zip(colors, sweep.index, strict=False):
        values = sweep.loc[test].to_numpy(dtype=float)
        shown = np.where(np.isnan(values), caps[test], values)
        ax.plot(alphas, shown, "-", color=color, lw=1.2, label=f"{test}: multiplier (ours)")
        failed = np.isnan(values)
        ax.plot(alphas[failed], shown[failed], "x", color=color, ms=8, mew=2)
        paper = [(a, published.get(a, {}).get(test, np.nan)) for a in alphas]
        ax.plot(*zip(*paper, strict=True), "o", mfc="none", color=color, ms=5, label="  paper")
        if proposed.get(test) is not None and np.isfinite(proposed[test]):
            ax.axhline(proposed[test], color=color, ls=":", lw=1, label="  proposed (ours)")
    ax.plot([], [], "kx", ms=8, mew=2, label="not converged (drawn at the cap)")
    ax.set_yscale("log")
    ax.set_xlabel("α (multiplier step, Eq. 41) [–]")
    ax.set_ylabel(f"iterations until {rule} [–]")
    ax.grid(True, which="major", alpha=0.3)
    legend_right(fig, ax)
    return fig


def convergence(
    traces: Mapping[str, Sequence[np.ndarray]],
    styles: Mapping[str, MethodStyle],
    threshold: float | None,
    energy_unit: str,
) -> Figure:
    """V1 and V2 (level 0 and 1 energies) against iteration, one line per method.

    Args:
        traces: ``{method_label: [trace_level0, trace_level1, ...]}``, energy per iteration.
        styles: Style per method label.
        threshold: The stopping threshold on V1, drawn as a dashed line (or None).
        energy_unit: Unit of the energies, for the axis labels.
    """
    n_levels = min(2, max(len(t) for t in traces.values()))
    fig = figure(9.0, 3.0, wspace=0.3)
    axes = fig.subplots(1, n_levels, squeeze=False)[0]
    for level, ax in enumerate(axes):
        for label, levels in traces.items():
            if level < len(levels) and levels[level].size:
                values = np.maximum(levels[level], 1e-12)
                marks = line_marks(styles, label, values.size)
                ax.plot(np.arange(values.size), values, lw=1, label=label, **marks)
        if level == 0 and threshold is not None:
            ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"V1 = {threshold:g}")
        log_axis(ax, "y")
        ax.set_xscale("symlog", linthresh=10)
        ax.set_xlim(left=0)
        ax.set_xlabel("iteration k [–]")
        ax.set_ylabel(f"V{level + 1}(q_k) [{energy_unit}]")
        ax.set_title(f"level {level} (V{level + 1})", fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
    legend_right(fig, axes[0])
    return fig
