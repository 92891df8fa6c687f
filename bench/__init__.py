"""The ikbench harness: runner, common verdicts, result rows, tables and the CLI."""

from bench.runner import Solve, results_frame, run, run_jobs, solve_one, write_results
from bench.table2 import PUBLISHED_MULTIPLIER, PUBLISHED_PROPOSED, alpha_sweep, table2

__all__ = (
    "PUBLISHED_MULTIPLIER",
    "PUBLISHED_PROPOSED",
    "Solve",
    "alpha_sweep",
    "results_frame",
    "run",
    "run_jobs",
    "solve_one",
    "table2",
    "write_results",
)
