"""The family figures: performance profiles, success against tolerance, and the
distribution of the priority gap."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib as mpl
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ikbench.bench.report.figures.axes import legend_right, line_marks, log_axis
from ikbench.bench.report.figures.svg import figure
from ikbench.bench.report.styles import MethodStyle, shade


def profiles(
    curves: Mapping[str, pd.DataFrame],
    styles: Mapping[str, MethodStyle],
    n_problems: int,
) -> Figure:
    """Performance profiles, one panel per metric.

    Args:
        curves: ``{metric title: profile}`` with index tau and one column per method.
        styles: Style per method label.
        n_problems: Problems in the profile, for the axis label.
    """
    fig = figure(9.0, 3.0, wspace=0.3)
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    for ax, (title, curve) in zip(axes, curves.items(), strict=True):
        for label in curve.columns:
            marks = line_marks(styles, label, len(curve))
            ax.step(curve.index, curve[label], where="post", lw=1.2, label=label, **marks)
        log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(f"τ: {title} ≤ τ × best method's [–]")
        ax.set_ylabel(f"fraction of {n_problems} problems [–]")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
    legend_right(fig, axes[0])
    return fig


def tolerance_curves(
    errors: Mapping[str, Mapping[str, np.ndarray]],
    styles: Mapping[str, MethodStyle],
) -> Figure:
    """Success rate against tolerance, one panel per error kind.

    Args:
        errors: ``{axis label: {method_label: final errors}}``; NaN counts as a failure.
        styles: Style per method label.
    """
    fig = figure(9.0, 3.0, wspace=0.3)
    axes = fig.subplots(1, len(errors), squeeze=False)[0]
    for ax, (axis_label, by_method) in zip(axes, errors.items(), strict=True):
        finite = np.concatenate([v[np.isfinite(v) & (v > 0)] for v in by_method.values()])
        low = 10 ** np.floor(np.log10(finite.min())) if finite.size else 1e-6
        high = 10 ** np.ceil(np.log10(finite.max())) if finite.size else 1.0
        taus = np.geomspace(low, max(high, low * 10), 300)
        for label, values in by_method.items():
            rate = [(np.nan_to_num(values, nan=np.inf) <= tau).mean() for tau in taus]
            marks = line_marks(styles, label, taus.size)
            ax.step(taus, rate, where="post", lw=1.2, label=label, **marks)
        log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(axis_label)
        ax.set_ylabel("fraction of solves within tolerance [–]")
        ax.grid(True, which="major", alpha=0.3)
    legend_right(fig, axes[0])
    return fig


def gap_boxes(
    gaps: Mapping[str, Mapping[str, np.ndarray]],
    energy_unit: Mapping[str, str],
    styles: Mapping[str, MethodStyle],
) -> Figure:
    """Distribution of the level-1 energy gap per method, one panel per robot.

    Args:
        gaps: ``{robot: {method_label: energy - reference}}``.
        energy_unit: Energy unit per robot, for the panel titles.
        styles: Style per method label (box colours).
    """
    columns = min(len(gaps), 3)
    rows = int(np.ceil(len(gaps) / columns))
    fig = figure(
        3.0 * columns + 0.9, 2.9 * rows, left_in=0.9, bottom_in=1.0, right=0.97, wspace=0.5,
        hspace=0.9,
    )  # fmt: skip
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, (robot, by_method) in zip(axes, gaps.items(), strict=False):
        labels = list(by_method)
        boxes = ax.boxplot([by_method[m] for m in labels], showfliers=True, patch_artist=True)
        for patch, label in zip(boxes["boxes"], labels, strict=True):
            patch.set_facecolor(shade(styles[label].color, 0.6))
            patch.set_edgecolor(styles[label].color)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=7)
        values = np.concatenate([np.asarray(v, dtype=float) for v in by_method.values()])
        values = values[np.isfinite(values)]
        positive = np.abs(values[values != 0])
        linthresh = 10 ** np.floor(np.log10(positive.min())) if positive.size else 1e-9
        ax.set_yscale("symlog", linthresh=linthresh)
        ax.yaxis.set_minor_formatter(mpl.ticker.NullFormatter())
        if values.size and values.min() >= 0:
            ax.set_ylim(bottom=0)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(f"{robot}: V2 − V2* [{energy_unit[robot]}]", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="y", alpha=0.3)
    for ax in axes[len(gaps) :]:
        ax.set_visible(False)
    return fig
