"""A whole ``ikbench run`` execution: executor, append-as-you-go store, resume, Ctrl-C.

Rows go to ``results.jsonl`` in the output directory as solves finish. ``--resume DIR``
keeps the rows already there and runs only the jobs whose :func:`bench.store.solve_key` is
missing. On Ctrl-C (SIGINT) or SIGTERM, ``results.csv`` is written from the store with
every finished row, and the command exits with status 130.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from bench.executors import Executor, executor_metadata, make_executor, solve_from_row
from bench.isolation import Job
from bench.runner import Solve, run_jobs, write_results
from bench.store import ResultStore, ordered_rows, row_key, solve_key


@dataclass
class SweepOptions:
    """Execution options of ``ikbench run``.

    Attributes:
        out_dir: Run directory (``results.jsonl`` and ``results.csv``).
        workers: Local worker processes (None: serial, in this process).
        dask: Dask scheduler address or ``local`` (None: no Dask).
        time_limit_s: Per-solve time limit in seconds (None: none).
        resume: Keep and skip the solves already in ``out_dir``'s store.
        quiet: No progress bar.
        plugins: Plugin specs, loaded in every worker as in the parent.
    """

    out_dir: Path
    workers: int | None = None
    dask: str | None = None
    time_limit_s: float | None = None
    resume: bool = False
    quiet: bool = False
    plugins: Sequence[str] = field(default_factory=tuple)


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextmanager
def _interrupt_on_sigterm() -> Iterator[None]:
    try:
        previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def write_partial_csv(store: ResultStore, jobs: Sequence[Job]) -> Path:
    """``results.csv`` from every row in the store, in job order."""
    rows = ordered_rows(store.rows, [solve_key(*job) for job in jobs])
    return write_results(pd.DataFrame(rows), store.path.parent)


def run_sweep(
    jobs: Sequence[Job], options: SweepOptions, executor: Executor | None = None
) -> tuple[list[Solve], dict[str, Any]]:
    """Run the jobs not yet stored; return every solve of ``jobs`` in job order and metadata.

    Raises:
        SystemExit: 130 after Ctrl-C / SIGTERM, once the finished rows are saved.
    """
    executor = executor or make_executor(
        workers=options.workers,
        dask=options.dask,
        time_limit_s=options.time_limit_s,
        plugins=options.plugins,
    )
    keys = [solve_key(*job) for job in jobs]
    with ResultStore(options.out_dir, resume=options.resume) as store:
        stored = {row_key(row): row for row in store.rows}
        todo = [job for job, key in zip(jobs, keys, strict=True) if key not in stored]
        start = time.perf_counter()
        try:
            with _interrupt_on_sigterm():
                new = run_jobs(todo, quiet=options.quiet, executor=executor, store=store)
        except KeyboardInterrupt:
            store.sync()
            path = write_partial_csv(store, jobs)
            print(
                f"\nikbench: interrupted; {len(store.rows)} of {len(jobs)} solves saved in "
                f"{store.path} and {path}; finish with: ikbench run ... --resume "
                f"{options.out_dir}",
                file=sys.stderr,
            )
            raise SystemExit(130) from None
    solves = _merge(jobs, keys, stored, new)
    meta = executor_metadata(executor, options.time_limit_s)
    meta.update(
        resumed_solves=len(jobs) - len(todo),
        new_solves=len(todo),
        execution_wall_s=round(time.perf_counter() - start, 3),
    )
    stray = len(set(stored) - set(keys))
    if stray:
        meta["stored_rows_not_in_run"] = stray
    return solves, meta


def _merge(
    jobs: Sequence[Job],
    keys: Sequence[Any],
    stored: dict[Any, dict[str, Any]],
    new: Sequence[Solve],
) -> list[Solve]:
    """Stored and new solves, in job order."""
    fresh = iter(new)
    return [
        solve_from_row(job, stored[key]) if key in stored else next(fresh)
        for job, key in zip(jobs, keys, strict=True)
    ]


def add_execution_arguments(parser: Any) -> None:
    """``--workers``, ``--dask``, ``--resume`` and ``--time-limit`` of ``ikbench run``."""
    parser.add_argument(
        "--workers", type=int, default=None, metavar="N", help="run solves in N local processes"
    )
    parser.add_argument(
        "--dask",
        default=None,
        metavar="ADDRESS",
        help="run solves on the Dask scheduler at ADDRESS ('local': a LocalCluster on "
        "127.0.0.1 with --workers workers, default 2)",
    )
    parser.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="complete the run in DIR (its results.jsonl), skipping finished solves; "
        "writes into DIR",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="per-solve wall-time limit; a solve over it is recorded as 'timeout' (runs "
        "solves in worker processes)",
    )


def sweep_options(args: Any) -> SweepOptions:
    """SweepOptions from parsed ``ikbench run`` arguments (``--resume DIR`` sets the output)."""
    if args.resume is not None:
        args.out = args.resume
    return SweepOptions(
        out_dir=args.out,
        workers=args.workers,
        dask=args.dask,
        time_limit_s=args.time_limit,
        resume=args.resume is not None,
        quiet=args.quiet,
        plugins=tuple(getattr(args, "plugin", None) or ()),
    )
