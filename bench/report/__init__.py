"""The report of a run, built from its results file alone (:mod:`ikbench.bench.results`):
summary.csv, the paper's tables, figures, and the self-contained report.html."""
