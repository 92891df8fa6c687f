"""results.csv: the columns of a result row, the one writer and the one reader of the file.

A row is one solve; its columns, with type, unit and meaning, are declared in
:mod:`ikbench.bench.schema` (and listed in docs/reports.md). Lengths are in mm and error
angles in degrees whatever the robot's unit; configurations are in rad; energies in the
problem's energy unit. In memory and in ``results.jsonl`` a list (``tags``,
``stop_levels``, ``non_default_params``) is a tuple and a vector (configurations, target
positions, traces, postures) a numpy array; this module's writer is where they become
text: in the CSV, a list is space-separated and a vector is space-separated numbers in one
cell (:func:`file_cell`).

:func:`read_results` turns a file into a typed frame: numbers as numbers, ``verified`` as
bool, lists as tuples, vectors as numpy arrays and each ``param_<name>`` cell as the value
it had (number, bool or text). Every consumer of a results file (the report, the console
tables, ``ikbench report``) reads it through this function.

Provenance: a row's ``env_id`` names the environment that produced it, the first 12 hex
digits of the SHA-256 of its sorted ``name=version`` list (:func:`environment_id`); the
list itself, ``{name: version}``, travels with the row in memory and in ``results.jsonl``
under :data:`ENVIRONMENT` and goes to ``run.json`` (``environments``), not into the CSV.
An older file's ``versions`` column (the ``name=version;...`` text of every row) is still
read, and gets the ``env_id`` of its text (:func:`legacy_environments`).

Per-iteration energy traces (``trace_energy_l{L}``, thousands of numbers per cell) are not
in results.csv but in ``traces.csv.gz`` beside it, one row per traced solve keyed by
:data:`TRACE_KEY`; :func:`read_results` joins them back when the file is there.
"""

from __future__ import annotations

import hashlib
import io
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ikbench.bench import schema

PARAM_PREFIX = "param_"
# Columns measured by a clock: the only ones that may differ between two runs of a suite.
TIMING_COLUMNS = schema.TIMING_COLUMNS


ENV_COLUMN = "env_id"
ENVIRONMENT = "environment"  # a row's {name: version}: in memory and results.jsonl only
LEGACY_VERSIONS = "versions"  # the ``name=version;...`` column of older files


def environment_id(environment: Mapping[str, str]) -> str:
    """The short id of an environment ``{name: version}``: 12 hex digits of the SHA-256 of
    its ``name=version`` items, sorted and joined by ``;``."""
    text = ";".join(sorted(f"{name}={version}" for name, version in environment.items()))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def parse_versions(text: Any) -> dict[str, str]:
    """``{name: version}`` of a ``name=version;...`` text (an older ``versions`` cell)."""
    pairs = (item.split("=", 1) for item in str(text or "").split(";") if "=" in item)
    return {name.strip(): version.strip() for name, version in pairs}


def row_environments(rows: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, str]]:
    """Every environment of ``rows`` by id, in first-seen order: each row's
    :data:`ENVIRONMENT` mapping, or the text of an older row's ``versions`` cell."""
    found: dict[str, dict[str, str]] = {}
    for row in rows:
        environment = _row_environment(row)
        if environment:
            found.setdefault(environment_id(environment), environment)
    return found


def _row_environment(row: Mapping[str, Any]) -> dict[str, str]:
    environment = row.get(ENVIRONMENT)
    if isinstance(environment, Mapping):
        return {str(k): str(v) for k, v in environment.items()}
    return parse_versions(row.get(LEGACY_VERSIONS))


def legacy_environments(results: pd.DataFrame) -> dict[str, dict[str, str]]:
    """The environments of a frame read from an older file, by the ``env_id`` its
    ``versions`` texts get (none for a file with ``env_id`` cells of its own)."""
    if LEGACY_VERSIONS not in results:
        return {}
    return row_environments({LEGACY_VERSIONS: text} for text in results[LEGACY_VERSIONS])


def file_cell(name: str, value: Any) -> Any:
    """The CSV cell of ``value`` in column ``name``: a vector as space-separated numbers
    (to its column's significant digits), a list as space-separated items; anything
    else (text already, numbers, missing values) as it is."""
    column = schema.column_of(name)
    if column is None or isinstance(value, str) or _missing(value):
        return value
    if column.dtype == "vector":
        return format_vector(value, column.digits)
    if column.dtype == "int_vector":
        return format_list(int(v) for v in np.asarray(value).ravel())
    if column.dtype in ("words", "ints"):
        return format_list(value)
    return value


def _file_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row as the CSV holds it: vectors and lists as text, its environment as ``env_id``
    alone."""
    row = {name: file_cell(name, value) for name, value in row.items()}
    environment = _row_environment(row)
    row.pop(ENVIRONMENT, None)
    if environment and ENV_COLUMN not in row:
        row[ENV_COLUMN] = environment_id(environment)
        row.pop(LEGACY_VERSIONS, None)
    return row


def format_vector(values: Iterable[float], digits: int = 12) -> str:
    """Space-separated floats, round-trippable to ``digits`` significant digits."""
    return " ".join(f"{v:.{digits}g}" for v in np.asarray(values, dtype=float).ravel())


def significant(values: Iterable[float], digits: int = 12) -> np.ndarray:
    """``values`` rounded to ``digits`` significant digits: the numbers
    :func:`format_vector` writes, as :func:`parse_vector` reads them back."""
    flat = np.asarray(values, dtype=float).ravel().tolist()
    if not flat:
        return np.zeros(0)
    # one %-format of every value, then one float() each: the same texts and numbers as
    # format(v, ".{digits}g") value by value, about a third faster for a configuration
    text = (f"%.{digits}g " * len(flat)) % tuple(flat)
    return np.array(list(map(float, text.split())))


def parse_vector(text: Any) -> np.ndarray:
    """Inverse of :func:`format_vector` (empty or missing gives an empty array)."""
    if not isinstance(text, str) or not text.strip():
        return np.zeros(0)
    return np.array([float(v) for v in text.split()])


def format_list(values: Iterable[Any]) -> str:
    """Space-separated items (tags, levels, parameter names)."""
    return " ".join(str(v) for v in values)


def method_params(row: Mapping[str, Any]) -> dict[str, Any]:
    """The method parameters of a row (its ``param_<name>`` cells that are set)."""
    return {
        key[len(PARAM_PREFIX) :]: value
        for key, value in row.items()
        if key.startswith(PARAM_PREFIX) and not _missing(value)
    }


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value))


def ordered_columns(columns: Iterable[str]) -> list[str]:
    """``columns`` in the file's order (see the module docstring)."""
    columns = list(columns)
    keys = {c: schema.order_key(i, c) for i, c in enumerate(columns)}
    return sorted(columns, key=keys.__getitem__)


def _write_csv(
    rows: Iterable[Mapping[str, Any]], target: Path | io.StringIO, compression: Any = None
) -> None:
    frame = pd.DataFrame([_file_row(row) for row in rows])
    for name in frame.columns:  # integers stay integers where some rows lack the column
        values = frame[name]
        whole = values.dtype.kind == "f" and (values.dropna() % 1 == 0).all()
        if schema.dtype_of(name) == "int" and whole:
            frame[name] = values.astype("Int64")
    frame[ordered_columns(frame.columns)].to_csv(target, index=False, compression=compression)


TRACES_NAME = "traces.csv.gz"
TRACE_COLUMN = re.compile(r"trace_energy_l\d+")
# What identifies a solve's row in a run: the problem, the variant and the attempts.
TRACE_KEY = ("suite", "problem_id", "problem_hash", "method_label", "budget_ms", "max_restarts")


def _split_traces(rows: Iterable[Mapping[str, Any]]) -> tuple[list[dict], list[dict]]:
    """(rows without trace columns, the keyed traces of the rows that have some)."""
    plain, traces = [], []
    for row in rows:
        row = dict(row)
        trace = {k: row.pop(k) for k in [k for k in row if TRACE_COLUMN.fullmatch(k)]}
        if any(np.size(v) and not (isinstance(v, str) and not v.strip()) for v in trace.values()):
            traces.append({**{k: row.get(k, "") for k in TRACE_KEY}, **trace})
        plain.append(row)
    return plain, traces


def write_results(rows: Iterable[Mapping[str, Any]], out_dir: Path) -> Path:
    """Write ``results.csv`` of ``rows`` into ``out_dir`` (created if needed), and their
    traces into ``traces.csv.gz`` (removed if no row has one); the CSV's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    plain, traces = _split_traces(rows)
    _write_csv(plain, out_dir / "results.csv")
    traces_path = out_dir / TRACES_NAME
    if traces:  # gzip without a time stamp: the same bytes for the same traces
        _write_csv(traces, traces_path, compression={"method": "gzip", "mtime": 0})
    else:
        traces_path.unlink(missing_ok=True)
    return out_dir / "results.csv"


def _parse_param(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            continue
    return text


def _as_float(column: pd.Series) -> pd.Series:
    try:
        return column.replace("", "nan").astype(float)
    except ValueError:  # text
        return column


def _as_int(column: pd.Series) -> pd.Series:
    if (column == "").any():
        return pd.array([pd.NA if v == "" else int(float(v)) for v in column], dtype="Int64")
    return column.astype(float).astype(int)


_CONVERT = {
    "text": lambda column: column,
    "int": _as_int,
    "bool": lambda column: column.str.lower().isin(("true", "1")),
    "words": lambda column: column.map(lambda text: tuple(text.split())),
    "ints": lambda column: column.map(lambda text: tuple(int(v) for v in text.split())),
    "vector": lambda column: column.map(parse_vector),
    "int_vector": lambda column: column.map(lambda text: parse_vector(text).astype(int)),
    "param": lambda column: pd.Series(map(_parse_param, column), index=column.index, dtype=object),
}


def _typed(name: str, column: pd.Series) -> pd.Series:
    dtype = schema.dtype_of(name)
    return _as_float(column) if dtype in (None, "float") else _CONVERT[dtype](column)


def read_results(path: Path | str | io.StringIO) -> pd.DataFrame:
    """The rows of a results.csv as a typed frame (see the module docstring).

    Missing numbers are NaN (``<NA>`` in integer columns), missing text is ``""`` and a
    parameter a row's method does not have is None.
    """
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except pd.errors.EmptyDataError:  # a run without solves
        return pd.DataFrame()
    if isinstance(path, str | Path):
        frame = _with_traces(frame, Path(path).parent / TRACES_NAME)
    if LEGACY_VERSIONS in frame and ENV_COLUMN not in frame:
        frame[ENV_COLUMN] = [
            environment_id(parse_versions(text)) if text else "" for text in frame[LEGACY_VERSIONS]
        ]
    return pd.DataFrame({name: _typed(name, frame[name]) for name in frame.columns})


# what every report and comparison reads, whatever the suites: a file without one is not
# ikbench's (the sections of some suites read more, named when they are missing)
CORE_COLUMNS = (
    "problem_id",
    "family",
    "robot",
    "method",
    "method_label",
    "status",
    "verified",
    "iterations",
    "wall_time_s",
    "time_per_iter_s",
)


class ResultsFileError(ValueError):
    """A results file lacks columns a report or a comparison reads (each named); the
    command line reports it as its other errors (this module imports nothing of ikbench
    beyond the schema, so that the report stays independent of the problems)."""


def read_checked_results(path: Path | str) -> pd.DataFrame:
    """:func:`read_results` of a file a report or a comparison will read.

    Raises:
        ResultsFileError: the file has columns but not :data:`CORE_COLUMNS`, every missing
            one named.
    """
    frame = read_results(path)
    missing = [name for name in CORE_COLUMNS if name not in frame.columns]
    if len(frame.columns) and missing:
        raise ResultsFileError(
            f"{path}: not a results file ikbench can read: no column {', '.join(missing)}"
        )
    return frame


def missing_column(
    exc: KeyError, frame: pd.DataFrame, path: Path | str, reader: str = "the report"
) -> ResultsFileError | None:
    """The error to raise for ``exc``, a KeyError that ``reader`` met in ``frame`` (read
    from ``path``), when it is about declared columns the file does not have; None for any
    other KeyError (a fault of the reader, raised as it is)."""
    words = dict.fromkeys(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", str(exc)))
    absent = [w for w in words if w not in frame.columns and schema.column_of(w) is not None]
    if not absent:
        return None
    return ResultsFileError(
        f"{path}: {reader} needs column {', '.join(absent)}, which the file does not have "
        "(a file from an older ikbench, or edited)"
    )


def _with_traces(frame: pd.DataFrame, traces_path: Path) -> pd.DataFrame:
    """``frame`` with the trace columns of ``traces.csv.gz`` joined by :data:`TRACE_KEY`
    (rows without a trace get empty cells); unchanged when there is no such file."""
    if not traces_path.is_file() or any(k not in frame for k in TRACE_KEY):
        return frame
    traces = pd.read_csv(traces_path, dtype=str, keep_default_na=False)
    key = list(TRACE_KEY)
    joined = frame.merge(traces.drop_duplicates(key), on=key, how="left", validate="many_to_one")
    return joined.fillna("")


def results_frame(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows (e.g. of solves in memory) as the typed frame :func:`read_results` would give
    for the file :func:`write_results` writes: the same columns, types and values."""
    buffer = io.StringIO()
    _write_csv(rows, buffer)
    buffer.seek(0)
    return read_results(buffer)
