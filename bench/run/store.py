"""The append-as-you-go result store: one JSON line per finished solve, and resume keys.

Rows have varying columns (per-level and per-target columns depend on the problem), so the
store is JSON Lines (``results.jsonl``): one self-describing object per line, appended and
flushed as each solve finishes, so a Ctrl-C, a killed worker or a killed ``ikbench`` keeps
every finished row. ``fsync`` runs at most once per ``sync_interval_s`` and on close (an OS
crash may lose the last second of rows; a killed process loses none). ``results.csv``, the
user-facing file, is written from the store at the end of a run and on interruption.

A solve is identified by :attr:`ikbench.bench.run.job.Job.key`: suite, problem hash, method,
parameters and the problem's seed. The suite is part of the key because a run makes one row
per (suite, problem, variant) job, and the same problem may appear in two suites.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ikbench.bench.run.job import SolveKey, row_key
from ikbench.problems.exceptions import IkBenchError

STORE_NAME = "results.jsonl"


class StoreError(IkBenchError):
    """The result store cannot be read or resumed."""


def _plain(value: Any) -> Any:
    """JSON fallback for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of a store file; a truncated last line (a run killed mid-write) is ignored.

    Raises:
        StoreError: a line other than the last one is not valid JSON.
    """
    rows: list[dict[str, Any]] = []
    lines = path.read_text().splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if number == len(lines):
                break
            raise StoreError(f"{path}:{number}: not a JSON row ({exc})") from None
    return rows


class ResultStore:
    """``results.jsonl`` in a run directory, appended one row per finished solve.

    Args:
        out_dir: Run directory (created if needed).
        resume: Keep the rows already stored (``--resume``); otherwise start empty.
        sync_interval_s: Longest time between two fsyncs, in seconds.
        retry_errors: With ``resume``, drop the stored ``error`` rows, so that their solves
            run again (``--retry-errors``).

    Raises:
        StoreError: ``resume`` and the directory has no store.
    """

    def __init__(
        self,
        out_dir: Path,
        *,
        resume: bool = False,
        sync_interval_s: float = 1.0,
        retry_errors: bool = False,
    ):
        self.path = self.check(out_dir, resume=resume)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict[str, Any]] = read_rows(self.path) if resume else []
        if retry_errors:
            self.rows = [row for row in self.rows if row.get("status") != "error"]
        self._rewrite()  # drops a truncated last line; empties the file for a fresh run
        self._file = self.path.open("a", encoding="utf-8")
        self._sync_interval = sync_interval_s
        self._last_sync = time.monotonic()

    @staticmethod
    def check(out_dir: Path, *, resume: bool) -> Path:
        """The store's path in ``out_dir``; raises :class:`StoreError` if a resume finds none."""
        path = Path(out_dir) / STORE_NAME
        if resume and not path.is_file():
            raise StoreError(f"cannot resume: {path} does not exist")
        return path

    def _rewrite(self) -> None:
        text = "".join(json.dumps(row, default=_plain) + "\n" for row in self.rows)
        self.path.write_text(text, encoding="utf-8")

    def append(self, row: Mapping[str, Any]) -> None:
        """Append one row and flush it to the OS (fsync at most every sync interval)."""
        self._file.write(json.dumps(dict(row), default=_plain) + "\n")
        self._file.flush()
        self.rows.append(dict(row))
        if time.monotonic() - self._last_sync >= self._sync_interval:
            self.sync()

    def sync(self) -> None:
        """fsync the store file."""
        os.fsync(self._file.fileno())
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """fsync and close."""
        if not self._file.closed:
            self.sync()
            self._file.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def ordered_rows(
    rows: Iterable[Mapping[str, Any]], keys_in_order: Iterable[SolveKey]
) -> list[dict[str, Any]]:
    """Rows sorted into job order (serial order); rows of other jobs follow, as stored."""
    position = {key: i for i, key in reversed(list(enumerate(keys_in_order)))}
    rows = [dict(r) for r in rows]
    return sorted(rows, key=lambda r: position.get(row_key(r), math.inf))
