"""``ikbench from-benchmark JSON --out DIR``: a saved pytest-benchmark run as results.csv.

Each solve benchmark of ``tests/benchmarks`` stores its harness row (the schema of
:mod:`ikbench.bench.results`) in ``extra_info["row"]``. This module writes those rows to
``DIR/results.csv`` with the timing columns taken from the benchmark statistics:

* ``wall_time_s`` is the **median** over the timed rounds (``time_per_iter_s`` follows);
* ``bench_min_s``, ``bench_median_s``, ``bench_mean_s``, ``bench_stddev_s``,
  ``bench_rounds``, ``bench_name`` and ``bench_group`` are added;
* ``single_solve_wall_s`` keeps the wall time of the judged (last) round.

``DIR/run.json`` records the JSON's machine and commit information. The CSV can then be
turned into the summary and HTML report with ``ikbench report DIR/results.csv``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ikbench.bench.results import row_environments, write_results
from ikbench.bench.run.metadata import provenance, write_metadata
from ikbench.problems.exceptions import IkBenchError


class BenchmarkJsonError(IkBenchError, ValueError):
    """The file is not a pytest-benchmark JSON with ikbench rows."""


def load_benchmark_json(path: Path) -> dict[str, Any]:
    """The parsed JSON of ``--benchmark-json`` or ``--benchmark-autosave``."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise BenchmarkJsonError(f"{path}: cannot read a benchmark JSON: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("benchmarks"), list):
        raise BenchmarkJsonError(f"{path}: no 'benchmarks' list; is it a pytest-benchmark JSON?")
    return data


def benchmark_row(benchmark: dict[str, Any], kinds: tuple[str, ...] = ("solve",)) -> dict | None:
    """The results.csv row of one benchmark entry, or None if it carries no ikbench row."""
    extra = benchmark.get("extra_info") or {}
    if "row" not in extra or extra.get("kind", "solve") not in kinds:
        return None
    stats = benchmark.get("stats") or {}
    row = dict(extra["row"])
    median = float(stats.get("median", math.nan))
    iterations = int(row.get("iterations") or 0)
    row["single_solve_wall_s"] = row.get("wall_time_s", math.nan)
    row["wall_time_s"] = median
    row["time_per_iter_s"] = median / iterations if iterations > 0 else math.nan
    for key in ("min", "median", "mean", "stddev"):
        row[f"bench_{key}_s"] = float(stats.get(key, math.nan))
    row["bench_rounds"] = int(stats.get("rounds", 0))
    row["bench_name"] = benchmark.get("fullname") or benchmark.get("name", "")
    row["bench_group"] = benchmark.get("group") or ""
    return row


def benchmark_rows(data: dict[str, Any], kinds: tuple[str, ...] = ("solve",)) -> list[dict]:
    """Rows of every benchmark of the given kinds (``solve``, ``per_iteration``)."""
    return [row for b in data["benchmarks"] if (row := benchmark_row(b, kinds)) is not None]


def convert(path: Path, out_dir: Path, kinds: tuple[str, ...] = ("solve",)) -> Path:
    """Write ``out_dir/results.csv`` and ``out_dir/run.json`` from a benchmark JSON."""
    data = load_benchmark_json(path)
    rows = benchmark_rows(data, kinds)
    if not rows:
        raise BenchmarkJsonError(
            f"{path}: no ikbench benchmark with a row in extra_info (kinds: {', '.join(kinds)}); "
            "was it saved by pytest tests/benchmarks with timing enabled?"
        )
    csv_path = write_results(rows, out_dir)
    commit = data.get("commit_info") or {}
    metadata = {
        "source": "pytest-benchmark",
        "benchmark_json": str(Path(path).resolve()),
        "date_utc": data.get("datetime", ""),
        "commit": commit.get("id", "unknown"),
        "machine": _machine(data.get("machine_info") or {}),
        "machine_info": data.get("machine_info") or {},
        "pytest_benchmark_version": data.get("version", ""),
        "wall_time": "median of the timed rounds",
        "suites": sorted({str(row.get("suite", "")) for row in rows}),
        **provenance(row_environments(rows)),
    }
    write_metadata(out_dir, metadata)
    return csv_path


def _machine(info: dict[str, Any]) -> str:
    cpu = info.get("cpu") or {}
    brand = cpu.get("brand_raw") or info.get("processor") or info.get("machine") or "unknown"
    cores = cpu.get("count")
    system = f"{info.get('system', '')} {info.get('machine', '')}".strip()
    parts = (brand, f"{cores} cores" if cores else "", system)
    return ", ".join(str(part) for part in parts if part)
