"""What the figures share: line marks per method label, log axes, the legend on the right."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib as mpl
import matplotlib.ticker
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ikbench.bench.report.styles import MethodStyle


def line_marks(styles: Mapping[str, MethodStyle], label: str, points: int) -> dict:
    """Line keyword arguments of a label: its style, markers spread along the curve and
    offset per label, so that curves that coincide still show every method."""
    style = styles[label]
    every = max(points // 6, 1)
    offset = (list(styles).index(label) * max(every // 4, 1)) % every
    return {
        "color": style.color,
        "marker": style.marker,
        "linestyle": style.linestyle,
        "markevery": (offset, every),
        "markersize": 4,
        "markerfacecolor": "white",
        "markeredgecolor": style.color,
    }


def log_axis(ax: Axes, which: str = "x") -> None:
    """A log axis with labels on major ticks only (minor labels overlap on short ranges)."""
    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    axis.set_minor_formatter(mpl.ticker.NullFormatter())
    axis.set_major_locator(mpl.ticker.LogLocator(numticks=6))


def legend_right(fig: Figure, ax: Axes, title: str | None = None) -> None:
    """The legend of ``ax``'s lines to the right of the plots (in the margin ``figure``
    leaves there), top-aligned."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        anchor = (fig.subplotpars.right + 0.01, fig.subplotpars.top)
        fig.legend(
            handles, labels, loc="upper left", bbox_to_anchor=anchor, fontsize=7, title=title
        )
