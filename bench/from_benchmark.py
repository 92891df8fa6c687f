"""``ikbench from-benchmark JSON --out DIR``: a saved pytest-benchmark run as results.csv.

Each solve benchmark of ``tests/benchmarks`` stores its harness row (the schema of
:mod:`bench.rows`) in ``extra_info["row"]``. This module writes those rows to
``DIR/results.csv`` with the timing columns taken from the benchmark statistics:

* ``wall_time_s`` is the **median** over the timed rounds (``time_per_iter_s`` follows);
* ``bench_min_s``, ``bench_median_s``, ``bench_mean_s``, ``bench_stddev_s``,
  ``bench_rounds``, ``bench_name`` and ``bench_group`` are added;
* ``single_solve_wall_s`` keeps the wall time of the judged (last) round.

``DIR/run.json`` records the JSON's machine and commit information. The CSV can then be
turned into the summary and HTML report with ``ikbench report DIR/results.csv``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from bench.metadata import write_metadata
from bench.runner import write_results
from problems.exceptions import IkBenchError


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


def benchmark_frame(data: dict[str, Any], kinds: tuple[str, ...] = ("solve",)) -> pd.DataFrame:
    """Rows of every benchmark of the given kinds (``solve``, ``per_iteration``)."""
    rows = [row for b in data["benchmarks"] if (row := benchmark_row(b, kinds)) is not None]
    return pd.DataFrame(rows)


def convert(path: Path, out_dir: Path, kinds: tuple[str, ...] = ("solve",)) -> Path:
    """Write ``out_dir/results.csv`` and ``out_dir/run.json`` from a benchmark JSON."""
    data = load_benchmark_json(path)
    frame = benchmark_frame(data, kinds)
    if frame.empty:
        raise BenchmarkJsonError(
            f"{path}: no ikbench benchmark with a row in extra_info (kinds: {', '.join(kinds)}); "
            "was it saved by pytest tests/benchmarks with timing enabled?"
        )
    csv_path = write_results(frame, out_dir)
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
        "suites": sorted(set(frame["suite"])) if "suite" in frame else [],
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


def add_from_benchmark_parser(sub: Any) -> None:
    """The ``from-benchmark`` sub-command."""
    parser = sub.add_parser(
        "from-benchmark", help="turn a saved pytest-benchmark JSON into results.csv"
    )
    parser.add_argument("json", type=Path, help="file written by --benchmark-json/--autosave")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--include-per-iteration",
        action="store_true",
        help="also add the per-iteration benchmarks (paper/singular) as rows",
    )


def cmd_from_benchmark(args: argparse.Namespace) -> int:
    """Convert and say where the CSV went."""
    kinds = ("solve", "per_iteration") if args.include_per_iteration else ("solve",)
    path = convert(args.json, args.out, kinds)
    print(f"wrote {path} ({len(pd.read_csv(path))} benchmarked solves)")
    return 0
