"""The practitioners' benchmark figure: success rate against the time budget per query."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from ikbench.bench.report.figures.axes import legend_right, log_axis
from ikbench.bench.report.figures.svg import figure
from ikbench.bench.report.styles import MethodStyle


def budget_curves(
    panels: Mapping[str, Mapping[str, np.ndarray]],
    budgets: np.ndarray,
    styles: Mapping[str, MethodStyle],
) -> Figure:
    """Success rate against time budget with its interval, one panel per robot.

    Args:
        panels: ``{robot: {method_label: rows of (rate, low, high) per budget}}``.
        budgets: Budgets, ms.
        styles: Style per method label.
    """
    width = min(3.2 * len(panels) + 1.8, 11.0)
    fig = figure(width, 3.0, right=1.0 - 1.7 / width, wspace=0.3)
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    for ax, (robot, curves) in zip(axes, panels.items(), strict=True):
        for label, values in curves.items():
            style = styles[label]
            ax.plot(
                budgets, values[:, 0], marker=style.marker, ms=3, ls=style.linestyle,
                color=style.color, label=label,
            )  # fmt: skip
            ax.fill_between(budgets, values[:, 1], values[:, 2], color=style.color, alpha=0.12)
        log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(robot, fontsize=9)
        ax.set_xlabel("time budget per query [ms]")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("fraction of queries solved [–]")
    legend_right(fig, axes[0])
    return fig
