"""Running a benchmark: the pipeline of a run (plan, solves, reference pass, outputs,
report), planning, solving one job and judging it, executors (serial, worker processes,
Dask), the append-as-you-go store and resume, run metadata."""
