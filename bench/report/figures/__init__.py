"""The report's matplotlib figures, returned as Figures (:func:`to_svg` makes them inline
SVG): the paper's (:mod:`.paper`), the postures (:mod:`.posture`), the families'
(:mod:`.families`) and the budget curves (:mod:`.budgets`); the method styles they draw with
are :mod:`ikbench.bench.report.styles`."""

from ikbench.bench.report.figures.budgets import budget_curves
from ikbench.bench.report.figures.families import gap_boxes, profiles, tolerance_curves
from ikbench.bench.report.figures.paper import alpha_iterations, convergence
from ikbench.bench.report.figures.posture import MARKER_GLYPHS, TARGET_MARKERS, Posture, postures
from ikbench.bench.report.figures.svg import figure, to_svg

__all__ = (
    "MARKER_GLYPHS",
    "TARGET_MARKERS",
    "Posture",
    "alpha_iterations",
    "budget_curves",
    "convergence",
    "figure",
    "gap_boxes",
    "postures",
    "profiles",
    "to_svg",
    "tolerance_curves",
)
