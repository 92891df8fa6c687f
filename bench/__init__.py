"""The ikbench harness, by job: ``results`` (the result file's columns, writer and reader),
``run`` (plan, solve and judge, executors, store), ``report`` (summary, tables, figures,
the HTML page, from a results file alone), ``measure`` (speed, harness overhead,
pytest-benchmark), ``cli`` (one module per command)."""
