"""Measurements of the harness and the methods themselves: time per iteration against the
Pinocchio floor, harness overhead, and the pytest-benchmark glue."""
