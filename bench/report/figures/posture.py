"""Robot postures in the world x-z plane: where a robot is at one configuration (geometry
from the rows), drawn one panel per method with its targets."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import matplotlib as mpl
import matplotlib.ticker
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ikbench.bench.report.figures.svg import figure
from ikbench.bench.report.styles import MethodStyle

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


def _links(pose: Posture) -> tuple[np.ndarray, list[int]]:
    """x and z of the robot drawn as polylines from the root to each leaf (NaN-separated, one
    line per posture), and the positions of the joint origins in it (each once, marked)."""
    n_joints = len(pose.points_mm) - len(pose.targets_mm)
    children: dict[int, list[int]] = {i: [] for i in range(len(pose.parents))}
    for child, parent in enumerate(pose.parents):
        if parent >= 0:
            children[int(parent)].append(child)
    vertices: list[np.ndarray | list[float]] = []
    marks: list[int] = []
    pending: list[tuple[int, int | None]] = [(0, None)]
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
