"""Matplotlib figures of the report, returned as inline SVG strings (text drawn as paths)."""

from __future__ import annotations

import hashlib
import io
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import matplotlib as mpl
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

_SVG_RC = {"svg.fonttype": "path", "svg.hashsalt": "ikbench", "font.size": 9}
TARGET_MARKERS = ("*", "D", "s", "^", "v", "P")
MARKER_GLYPHS = {"*": "★", "D": "◆", "s": "■", "^": "▲", "v": "▼", "P": "✚"}


@dataclass(frozen=True)
class Posture:
    """Where a robot is at one configuration, in mm in the world frame.

    Attributes:
        points_mm: Every joint origin (the root first), then every target's frame, (n, 3).
        parents: Index of each point's parent joint (-1 for the root), shape (n,).
        targets_mm: Desired position of each target, (n_targets, 3); NaN where unknown.
        target_levels: Priority level of each target (0 = highest).
    """

    points_mm: np.ndarray
    parents: np.ndarray
    targets_mm: np.ndarray
    target_levels: np.ndarray

    @property
    def frames_mm(self) -> np.ndarray:
        """Where each target's frame is."""
        return self.points_mm[len(self.points_mm) - len(self.targets_mm) :]


def figure(
    width_in: float,
    height_in: float,
    *,
    left_in: float = 0.65,
    right: float = 0.78,
    bottom_in: float = 0.5,
    top_in: float = 0.3,
    wspace: float = 0.35,
    hspace: float = 0.3,
) -> Figure:
    """A Figure with the report's defaults (no pyplot, no global state).

    Margins are fixed (in inches, or a fraction for ``right``, where a legend may go) rather
    than computed by a layout engine, which would cost a full extra draw per figure.
    """
    with mpl.rc_context(_SVG_RC):
        fig = Figure(figsize=(width_in, height_in))
    fig.subplots_adjust(
        left=left_in / width_in,
        right=right,
        bottom=bottom_in / height_in,
        top=1.0 - top_in / height_in,
        wspace=wspace,
        hspace=hspace,
    )
    return fig


def to_svg(fig: Figure, key: str = "") -> str:
    """Inline SVG markup of ``fig``: no XML prolog, no metadata, ids unique in the page.

    Args:
        fig: The figure (closed afterwards by dropping it; no pyplot state is involved).
        key: Text unique to this figure in the page (e.g. its caption); element ids get a
            prefix hashed from it and the SVG, so that a page's figures never share an id
            and the same input gives the same markup.
    """
    buffer = io.StringIO()
    with mpl.rc_context(_SVG_RC):
        fig.savefig(buffer, format="svg", metadata={"Date": None})
    text = buffer.getvalue()
    text = text[text.index("<svg") :]
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, flags=re.DOTALL)
    prefix = "f" + hashlib.sha1((key + text).encode()).hexdigest()[:10] + "-"
    text = re.sub(r'\bid="([^"]+)"', rf'id="{prefix}\1"', text)
    text = re.sub(r'href="#([^"]+)"', rf'href="#{prefix}\1"', text)
    text = re.sub(r"url\(#([^)]+)\)", rf"url(#{prefix}\1)", text)
    return text


class MethodStyle(NamedTuple):
    """How one method variant is drawn in every figure: colour, marker and line style."""

    color: str
    marker: str
    linestyle: str | tuple


# Okabe & Ito's colour-blind-safe palette, then Paul Tol's muted one for more methods.
OKABE_ITO = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
             "#F0E442")  # fmt: skip
TOL_MUTED = ("#882255", "#117733", "#332288", "#DDCC77", "#88CCEE", "#44AA99", "#999933",
             "#AA4499")  # fmt: skip
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "h", "*", "p")
LINESTYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1)))
# The built-in methods keep their colour, marker and line in every report; other methods
# (plugins, peers) take the next free ones in order of their names.
FIXED_STYLES = {
    "spring_zeta": MethodStyle(OKABE_ITO[0], "o", "-"),
    "multiplier": MethodStyle(OKABE_ITO[1], "s", "-"),
    "dls_nullspace": MethodStyle(OKABE_ITO[2], "^", "-"),
    "hqp": MethodStyle(OKABE_ITO[3], "v", "--"),
    "mink": MethodStyle(OKABE_ITO[4], "D", "-."),
    "spring": MethodStyle(OKABE_ITO[6], "X", ":"),
}


def _shade(color: str, amount: float) -> str:
    """``color`` mixed with white (amount > 0) or black (amount < 0)."""
    rgb = np.array(mpl.colors.to_rgb(color))
    mixed = rgb + (1.0 - rgb) * amount if amount > 0 else rgb * (1.0 + amount)
    return mpl.colors.to_hex(np.clip(mixed, 0.0, 1.0))


def method_styles(results: pd.DataFrame) -> dict[str, MethodStyle]:
    """A style per method label of ``results``, the same in every figure of a report.

    Each method has a fixed colour, marker and line (:data:`FIXED_STYLES`, else the next free
    ones by method name). A method's default variant (its label with no non-default
    parameter; else its first label) gets the method's colour; further variants of it (a
    parameter sweep) get shades of that colour and other line styles, so a sweep reads as
    one family of curves.
    """
    variants = results[["method", "method_label"]].astype(str).drop_duplicates()
    defaults = set()
    if "non_default_params" in results:
        plain = results["non_default_params"].map(lambda names: not tuple(names or ()))
        defaults = set(results.loc[plain, "method_label"].astype(str))
    methods = sorted(set(variants["method"]))
    used = {style.color for style in FIXED_STYLES.values()}
    free_colors = [c for c in (*OKABE_ITO, *TOL_MUTED) if c not in used]
    free_markers = [m for m in MARKERS if m not in {st.marker for st in FIXED_STYLES.values()}]
    base: dict[str, MethodStyle] = {}
    for i, method in enumerate(m for m in methods if m not in FIXED_STYLES):
        base[method] = MethodStyle(
            free_colors[i % len(free_colors)],
            free_markers[i % len(free_markers)],
            LINESTYLES[i % len(LINESTYLES)],
        )
    styles: dict[str, MethodStyle] = {}
    for method in methods:
        style = FIXED_STYLES.get(method) or base[method]
        labels = variants.loc[variants["method"] == method, "method_label"].tolist()
        default = next((label for label in labels if label in defaults), None)
        default = default or (method if method in labels else labels[0])
        ordered = [default, *(label for label in labels if label != default)]
        shades = np.linspace(-0.45, 0.6, len(ordered) - 1) if len(ordered) > 1 else []
        styles[default] = style
        for k, (label, amount) in enumerate(zip(ordered[1:], shades, strict=True)):
            linestyle = LINESTYLES[(k + 1) % len(LINESTYLES)]
            styles[label] = MethodStyle(_shade(style.color, float(amount)), style.marker, linestyle)
    return styles


def method_colors(results: pd.DataFrame) -> dict[str, str]:
    """The colour of each method label (:func:`method_styles`)."""
    return {label: style.color for label, style in method_styles(results).items()}


def _marks(styles: Mapping[str, MethodStyle], label: str, points: int) -> dict:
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


def _log_axis(ax: Axes, which: str = "x") -> None:
    """A log axis with labels on major ticks only (minor labels overlap on short ranges)."""
    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    axis.set_minor_formatter(mpl.ticker.NullFormatter())
    axis.set_major_locator(mpl.ticker.LogLocator(numticks=6))


def _legend_right(fig: Figure, ax: Axes, title: str | None = None) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        anchor = (fig.subplotpars.right + 0.01, fig.subplotpars.top)
        fig.legend(
            handles, labels, loc="upper left", bbox_to_anchor=anchor, fontsize=7, title=title
        )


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
    colors = mpl.colormaps["tab10"].colors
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
    _legend_right(fig, ax)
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
                marks = _marks(styles, label, values.size)
                ax.plot(np.arange(values.size), values, lw=1, label=label, **marks)
        if level == 0 and threshold is not None:
            ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"V1 = {threshold:g}")
        _log_axis(ax, "y")
        ax.set_xscale("symlog", linthresh=10)
        ax.set_xlim(left=0)
        ax.set_xlabel("iteration k [–]")
        ax.set_ylabel(f"V{level + 1}(q_k) [{energy_unit}]")
        ax.set_title(f"level {level} (V{level + 1})", fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
    _legend_right(fig, axes[0])
    return fig


def _links(pose: Posture) -> tuple[np.ndarray, list[int]]:
    """x and z of the robot drawn as polylines from the root to each leaf (NaN-separated, one
    line per posture), and the positions of the joint origins in it (each once, marked)."""
    n_joints = len(pose.points_mm) - len(pose.targets_mm)
    children: dict[int, list[int]] = {i: [] for i in range(len(pose.parents))}
    for child, parent in enumerate(pose.parents):
        if parent >= 0:
            children[int(parent)].append(child)
    vertices, marks, pending = [], [], [(0, None)]
    while pending:
        point, start = pending.pop()
        stroke = [point] if start is None else [start, point]
        while children[point]:
            point, *others = children[point]
            pending += [(other, stroke[-1]) for other in reversed(others)]
            stroke.append(point)
        for index in stroke:
            if index < n_joints and (start is None or index != stroke[0]):
                marks.append(len(vertices))
            vertices.append(pose.points_mm[index])
        vertices.append([np.nan] * 3)
    return np.array(vertices)[:, [0, 2]], marks


def _draw_posture(ax: Axes, pose: Posture, color: str) -> None:
    links, joints = _links(pose)
    ax.plot(links[:, 0], links[:, 1], "-o", markevery=joints, color=color, lw=2, ms=3, zorder=2)
    for i, level in enumerate(pose.target_levels):
        marker = TARGET_MARKERS[i % len(TARGET_MARKERS)]
        tx, _, tz = pose.targets_mm[i]
        fx, _, fz = pose.frames_mm[i]
        if np.isfinite(tx):
            ax.plot([fx, tx], [fz, tz], ":", color="0.5", lw=0.8, zorder=1)
            edge = "crimson" if level == 0 else "royalblue"
            ax.plot(tx, tz, marker, color=edge, ms=9 if marker == "*" else 6, zorder=3)
        ax.plot(fx, fz, marker, mfc="white", mec="k", ms=4, zorder=4)


def postures(
    poses: Mapping[str, Posture],
    styles: Mapping[str, MethodStyle],
    columns: int = 6,
    initial: Posture | None = None,
) -> Figure:
    """Final postures in the world x–z plane, one panel per method, targets drawn.

    Args:
        poses: ``{method_label: posture}``.
        styles: Style per method label.
        columns: Panels per row.
        initial: The initial posture, drawn in light grey in every panel.
    """
    n = len(poses)
    cols = min(columns, n)
    rows = int(np.ceil(n / cols))
    width, height = 1.75 * cols + 0.6, 1.95 * rows + 0.3
    fig = figure(width, height, right=1 - 0.1 / width, top_in=0.25, wspace=0.08, hspace=0.3)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    drawn = [*poses.values(), *([initial] if initial is not None else [])]
    all_points = np.vstack(
        [np.vstack([p.points_mm, p.targets_mm[np.isfinite(p.targets_mm[:, 0])]]) for p in drawn]
    )
    low, high = all_points.min(axis=0) - 150.0, all_points.max(axis=0) + 150.0
    for ax, (label, pose) in zip(axes.ravel(), poses.items(), strict=False):
        if initial is not None:
            links = _links(initial)[0]
            ax.plot(links[:, 0], links[:, 1], "-", color="0.8", lw=1.5, zorder=0)
        _draw_posture(ax, pose, styles[label].color)
        ax.set_title(label, fontsize=7)
        ax.set_aspect("equal")
        ax.set_xlim(min(low[0], -150.0), high[0])
        ax.set_ylim(min(low[2], -50.0), high[2])
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(mpl.ticker.MaxNLocator(3))
        ax.yaxis.set_major_locator(mpl.ticker.MaxNLocator(4))
        ax.grid(True, alpha=0.25)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("x [mm]", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("z [mm]", fontsize=8)
    return fig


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
            marks = _marks(styles, label, len(curve))
            ax.step(curve.index, curve[label], where="post", lw=1.2, label=label, **marks)
        _log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(f"τ: {title} ≤ τ × best method's [–]")
        ax.set_ylabel(f"fraction of {n_problems} problems [–]")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
    _legend_right(fig, axes[0])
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
            marks = _marks(styles, label, taus.size)
            ax.step(taus, rate, where="post", lw=1.2, label=label, **marks)
        _log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(axis_label)
        ax.set_ylabel("fraction of solves within tolerance [–]")
        ax.grid(True, which="major", alpha=0.3)
    _legend_right(fig, axes[0])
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
            patch.set_facecolor(_shade(styles[label].color, 0.6))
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
        _log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(robot, fontsize=9)
        ax.set_xlabel("time budget per query [ms]")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].set_ylabel("fraction of queries solved [–]")
    _legend_right(fig, axes[0])
    return fig
