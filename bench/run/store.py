"""The append-as-you-go result store: one JSON line per finished solve, and resume keys.

Rows have varying columns (per-level and per-target columns depend on the problem), so the
store is JSON Lines (``results.jsonl``): one self-describing object per line, appended and
flushed as solves finish (the rows that finish together, a group judged in one pass or a
worker's message, in one write), so a Ctrl-C, a killed worker or a killed ``ikbench`` keeps
every finished row. ``fsync`` runs at most once per ``sync_interval_s`` and on close (an OS
crash may lose the last second of rows; a killed process loses none); between writes it
runs in a thread of its own (:class:`BackgroundSync`), so that the solves do not wait for
the disk. ``results.csv``, the
user-facing file, is written from the same rows at the end of a run and on interruption.

A row holds its values as :mod:`ikbench.bench.schema` declares them: vectors (numpy arrays)
and lists (tuples) are JSON arrays in the file and are typed back on reading
(:func:`typed_row`; an older store's space-separated text too). Rows are encoded with
orjson (:func:`encode_row`: about 3 us a row, against 33 us for the standard library's
``json``, which spent most of a solve's harness time formatting floats). JSON has no NaN
or infinity: NaN is written as ``null`` (a row holds no None), an infinity as the text
``"Infinity"`` or ``"-Infinity"``, and both are read back as floats; an older store's
``NaN`` / ``Infinity`` literals are read as before.

After the reference pass (:mod:`ikbench.bench.run.reference_pass`), the store is rewritten
once (atomically) with the rows' reference columns and one *reference record* per problem
(a line ``{"best_known": {...}}``: the best known optima and the digest of the finals they
were polished from), so that ``results.jsonl`` holds what ``results.csv`` holds, and a
resume reuses a problem's record instead of polishing its finals again.

A solve is identified by :attr:`ikbench.bench.run.job.Job.key`: suite, problem hash, method,
parameters and the problem's seed. The suite is part of the key because a run makes one row
per (suite, problem, variant) job, and the same problem may appear in two suites.
"""

from __future__ import annotations

import json
import math
import operator
import os
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from ikbench.bench import schema
from ikbench.bench.results import parse_vector
from ikbench.bench.run.job import SolveKey, row_key
from ikbench.problems.exceptions import IkBenchError

STORE_NAME = "results.jsonl"
RECORD_KEY = "best_known"  # the one key of a reference record's line
ProblemKey = tuple[str, str]  # (problem id, content hash)


class StoreError(IkBenchError):
    """The result store cannot be read or resumed."""


def _plain(value: Any) -> Any:
    """JSON fallback for what orjson does not encode itself (numpy scalars and arrays of
    other kinds or layouts)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


_ORJSON = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE
_INFINITIES = {math.inf: "Infinity", -math.inf: "-Infinity"}
_INFINITY_TEXTS = {text: value for value, text in _INFINITIES.items()}
_INFINITY_SET = frozenset(_INFINITIES)


def _is_infinite(value: Any) -> bool:
    """Whether ``value`` is an infinite float or a float array holding one."""
    kind = value.__class__
    if kind is float or kind is np.float64:
        return value in _INFINITIES
    if kind is np.ndarray and value.dtype.kind == "f" and value.size:
        if value.size <= 64:  # a few comparisons in C cost less than a numpy call
            values = value.ravel().tolist()
            return math.inf in values or -math.inf in values
        return bool(np.isinf(value).any())
    return False


def _has_infinity(row: Mapping[str, Any]) -> bool:
    """Whether a value of ``row`` is infinite (:func:`_is_infinite`).

    The rows of one structure share their columns: for each set of columns, the scalars'
    and the declared vectors' getters are made once (:func:`_getters`), and the scalars are
    looked up in the set of both infinities in one C-level pass (a Python loop over a row's
    values costs more than encoding it; a set look-up is one hash and at most one ``==`` a
    value, against two ``==`` for two ``in`` tests). A row that does not fit (an array or
    a list where a scalar is declared, a declared vector that is not a small 1-d array) is
    checked value by value.
    """
    scalars, vectors = _getters(tuple(row))
    try:
        if not _INFINITY_SET.isdisjoint(scalars(row)):
            return True
    except TypeError:  # an unhashable value among the scalars (an array, a list)
        return _has_infinity_slowly(row)
    for value in vectors(row):
        if value.__class__ is not np.ndarray or value.ndim != 1 or value.size > 64:
            return _has_infinity_slowly(row)
        if not _INFINITY_SET.isdisjoint(value.tolist()):
            return True
    return False


def _has_infinity_slowly(row: Mapping[str, Any]) -> bool:
    """:func:`_has_infinity`, value by value."""
    return any(_is_infinite(value) for value in row.values())


# the columns that may hold an infinity: scalars of these types (None: undeclared), and
# float vectors (text, bool, tuples, the environment and integer vectors cannot)
_SCALAR_TYPES = ("float", "int", "param", None)
_GETTERS: dict[tuple[str, ...], tuple[Any, Any]] = {}
GETTERS_KEPT = 1024  # column sets whose getters are kept (all forgotten beyond)


_LAST_GETTERS: list[Any] = [(), None]  # the column set last asked for, and its getters


def _getters(names: tuple[str, ...]) -> tuple[Any, Any]:
    """(scalars, vectors): functions giving a row's values, as tuples, of the columns
    ``names`` declared as scalars that may be infinite, and of those declared as float
    vectors. The set last asked for is compared, not hashed (the rows of a group share
    their names, and comparing them costs less than hashing them)."""
    if names == _LAST_GETTERS[0]:
        return _LAST_GETTERS[1]
    getters = _GETTERS.get(names)
    if getters is None:
        if len(_GETTERS) >= GETTERS_KEPT:
            _GETTERS.clear()
        types = [schema.dtype_of(name) for name in names]
        getters = _GETTERS[names] = (
            _tuple_getter([n for n, t in zip(names, types, strict=True) if t in _SCALAR_TYPES]),
            _tuple_getter([n for n, t in zip(names, types, strict=True) if t == "vector"]),
        )
    _LAST_GETTERS[:] = [names, getters]
    return getters


def _tuple_getter(names: list[str]) -> Any:
    """A function giving a mapping's values of ``names`` as a tuple (empty for none)."""
    if not names:
        return lambda row: ()
    if len(names) == 1:
        return lambda row, name=names[0]: (row[name],)
    return operator.itemgetter(*names)


def _infinities_marked(row: Mapping[str, Any]) -> Mapping[str, Any]:
    """``row``, or a copy with its infinities as text (orjson would write them as null,
    which reads back as NaN): a scalar as ``"Infinity"`` / ``"-Infinity"``, a vector as a
    list with those texts (and None for NaN)."""
    if not _has_infinity(row):
        return row
    marked = dict(row)
    for name, value in row.items():
        if not _is_infinite(value):
            continue
        if isinstance(value, np.ndarray):
            values = value.ravel().tolist()
            marked[name] = [_INFINITIES.get(v, None if math.isnan(v) else v) for v in values]
        else:
            marked[name] = _INFINITIES[value]
    return marked


def encode_row(row: Mapping[str, Any]) -> bytes:
    """One line of the store: ``row`` as JSON, newline-terminated (NaN as ``null``,
    infinities as text; a value orjson refuses, e.g. an int beyond 64 bits, falls back to
    the standard library's encoder)."""
    marked = _infinities_marked(row)
    try:
        return orjson.dumps(marked, default=_plain, option=_ORJSON)
    except TypeError:  # orjson.JSONEncodeError
        return (json.dumps(dict(marked), default=_plain) + "\n").encode()


def _typed(name: str, value: Any) -> Any:
    """A stored value as a row holds it (:mod:`ikbench.bench.schema`): JSON arrays (and an
    older store's space-separated text) as numpy arrays or tuples, ``null`` as NaN and the
    texts of infinities as floats in every scalar column that may hold one (a text
    parameter spelled ``Infinity`` would come back a float too)."""
    if value is None:
        return math.nan
    dtype = schema.dtype_of(name)
    if isinstance(value, str) and value in _INFINITY_TEXTS and dtype in _SCALAR_TYPES:
        return _INFINITY_TEXTS[value]
    if dtype in ("vector", "int_vector"):
        values = parse_vector(value) if isinstance(value, str) else np.asarray(value, dtype=float)
        return values.astype(int) if dtype == "int_vector" else values
    if dtype in ("words", "ints") and isinstance(value, str | list):
        items = value.split() if isinstance(value, str) else value
        return tuple(int(v) for v in items) if dtype == "ints" else tuple(map(str, items))
    return value


def typed_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row read from the store, typed as the row builder made it."""
    return {name: _typed(name, value) for name, value in row.items()}


def read_lines(path: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(rows, reference records) of a store file, as JSON holds them; a truncated last
    line (a run killed mid-write) is ignored.

    Raises:
        StoreError: a line other than the last one is not valid JSON.
    """
    rows: list[dict[str, Any]] = []
    records: list[dict[str, Any]] = []
    lines = path.read_text().splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            item = json.loads(line)
        except json.JSONDecodeError as exc:
            if number == len(lines):
                break
            raise StoreError(f"{path}:{number}: not a JSON row ({exc})") from None
        if set(item) == {RECORD_KEY}:
            records.append(item[RECORD_KEY])
        else:
            rows.append(item)
    return rows, records


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a store file as JSON holds them (vectors as lists); see
    :func:`read_lines`."""
    return read_lines(path)[0]


class BackgroundSync:
    """One fsync at a time of a store's file, in a thread (``os.fsync`` releases the GIL):
    a run's solves go on while the disk catches up (an fsync took about 3 ms on the 2-core
    VM, 6 us of every row's harness time when the run waited for it). A failure is raised
    by the next :meth:`wait`.
    """

    def __init__(self) -> None:
        self._thread: threading.Thread | None = None
        self._error: OSError | None = None

    def start(self, file: Any) -> bool:
        """Start an fsync of ``file``'s descriptor; False (none started) while the last one
        still runs. Raises the last one's error."""
        if self._thread is not None:
            if self._thread.is_alive():
                return False
            self.wait()
        self._thread = threading.Thread(
            target=self._sync, args=(file.fileno(),), name="ikbench-store-fsync", daemon=True
        )
        self._thread.start()
        return True

    def _sync(self, descriptor: int) -> None:
        try:
            os.fsync(descriptor)
        except OSError as exc:
            self._error = exc

    def wait(self) -> None:
        """Wait for the fsync under way, if any; raise its error, if it failed."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        error, self._error = self._error, None
        if error is not None:
            raise error


def _record_key(record: Mapping[str, Any]) -> ProblemKey:
    return str(record["problem_id"]), str(record["problem_hash"])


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
        rows, records = read_lines(self.path) if resume else ([], [])
        self.rows: list[dict[str, Any]] = [typed_row(row) for row in rows]
        self.references: dict[ProblemKey, dict[str, Any]] = {
            _record_key(record): record for record in records
        }
        if retry_errors:
            self.rows = [row for row in self.rows if row.get("status") != "error"]
        self._sync_interval = sync_interval_s
        self._write()  # drops a truncated last line; empties the file for a fresh run
        self._file = self.path.open("ab")
        self._last_sync = time.monotonic()
        self._background = BackgroundSync()

    @staticmethod
    def check(out_dir: Path, *, resume: bool) -> Path:
        """The store's path in ``out_dir``; raises :class:`StoreError` if a resume finds none."""
        path = Path(out_dir) / STORE_NAME
        if resume and not path.is_file():
            raise StoreError(f"cannot resume: {path} does not exist")
        return path

    def _write(self) -> None:
        """The file from :attr:`rows` and :attr:`references`, replaced atomically (a kill
        leaves the old file or the new one, never a mix)."""
        lines = [encode_row(row) for row in self.rows]
        lines += [  # a record nests its values: the standard library keeps its NaN
            (json.dumps({RECORD_KEY: record}, default=_plain) + "\n").encode()
            for record in self.references.values()
        ]
        temporary = self.path.with_name(f".{self.path.name}.tmp")
        with temporary.open("wb") as file:
            file.write(b"".join(lines))
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, self.path)

    def rewrite(
        self, rows: Iterable[Mapping[str, Any]], references: Iterable[Mapping[str, Any]]
    ) -> None:
        """Replace the stored rows by ``rows`` of the same solves (e.g. with their reference
        columns), in the stored order, and add or replace the reference records (each with
        ``problem_id`` and ``problem_hash``).

        Raises:
            StoreError: a row of ``rows`` is not stored.
        """
        updated = {row_key(row): dict(row) for row in rows}
        stored = [row_key(row) for row in self.rows]
        missing = set(updated) - set(stored)
        if missing:
            raise StoreError(f"{len(missing)} rows to rewrite are not in {self.path}")
        self.rows = [updated.get(key, row) for key, row in zip(stored, self.rows, strict=True)]
        self.references.update((_record_key(record), dict(record)) for record in references)
        self._background.wait()
        self._file.close()
        self._write()
        self._file = self.path.open("ab")
        self._last_sync = time.monotonic()

    def append(self, row: Mapping[str, Any], encoded: bytes | None = None) -> None:
        """Append one row and flush it to the OS (fsync at most every sync interval);
        ``encoded``: its line as :func:`encode_row` made it (in a worker process)."""
        self.extend([row], [encoded])

    def extend(
        self, rows: Sequence[Mapping[str, Any]], encoded: Sequence[bytes | None] | None = None
    ) -> None:
        """Append rows that finished together (a group, a worker's message) in one write,
        and flush them to the OS (fsync at most every sync interval); ``encoded``: each
        row's line as :func:`encode_row` made it, or None (made here)."""
        lines = encoded if encoded is not None else [None] * len(rows)
        self._file.write(
            b"".join(
                encode_row(row) if line is None else line
                for row, line in zip(rows, lines, strict=True)
            )
        )
        self._file.flush()
        self.rows.extend(map(dict, rows))
        now = time.monotonic()
        if now - self._last_sync >= self._sync_interval and self._background.start(self._file):
            self._last_sync = now

    def sync(self) -> None:
        """fsync the store file now (after the one in the background, if any).

        Raises:
            OSError: this fsync or the last one in the background failed.
        """
        self._background.wait()
        os.fsync(self._file.fileno())
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """fsync and close (the file is closed even when the fsync fails)."""
        if not self._file.closed:
            try:
                self.sync()
            finally:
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
    copies = [dict(r) for r in rows]
    return sorted(copies, key=lambda r: position.get(row_key(r), math.inf))
