"""The selection of ``ikbench run`` and its record (:mod:`ikbench.bench.run.record`).

A run that starts writes ``selection.json`` before any solve. ``--resume DIR`` takes every
option it is not given from that record, so that ``ikbench run --resume DIR`` alone
continues the run; a given option that changes the set of jobs is an error, one that only
changes what the remaining rows hold (``--repeat``, ``--time-limit``, ``--plugin``,
``--no-reference``) a warning. A directory without a record (an older ikbench's run) is
resumed from the command line alone, as before, with a warning.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ikbench.bench.run.job import Job, row_key
from ikbench.bench.run.plan import Selection
from ikbench.bench.run.record import (
    RECORD_NAME,
    RUN_OPTIONS,
    Difference,
    RecordError,
    RunRecord,
    jobs_digest,
    plugin_spec,
)
from ikbench.bench.run.store import STORE_NAME, read_rows
from ikbench.methods import load_plugins
from ikbench.problems import Status
from ikbench.problems.suites import DEFAULT_SIZE

# Recorded options whose parser default is None, so that a resume sees what was given.
UNSET_DEFAULTS = {"size": None, "restarts": None, "no_reference": None}
DEFAULTS = {**{o.dest: o.default for o in RUN_OPTIONS}, "size": DEFAULT_SIZE}


def _json_value(value: Any) -> Any:
    """An option's value as JSON holds it (paths as strings, sequences as lists)."""
    if isinstance(value, (list, tuple)):
        return [str(v) if isinstance(v, Path) else v for v in value]
    return value


def given_options(args: argparse.Namespace) -> dict[str, Any]:
    """The recorded options given on the command line, by ``dest``."""
    values = {o.dest: getattr(args, o.dest, None) for o in RUN_OPTIONS}
    return {dest: _json_value(value) for dest, value in values.items() if value is not None}


def _warn(message: str) -> None:
    print(f"ikbench: warning: {message}", file=sys.stderr)


@dataclass
class Settled:
    """The options a run goes on with.

    Attributes:
        resume: The ``--resume`` directory (None: a new run).
        record: The resumed run's record (None: a new run or an older ikbench's run).
        job_changes: Given options that change the recorded run's jobs.
        row_changes: Given options that change only what the remaining rows hold.
    """

    resume: Path | None = None
    record: RunRecord | None = None
    job_changes: list[Difference] = field(default_factory=list)
    row_changes: list[Difference] = field(default_factory=list)


def _recorded_values(record: RunRecord) -> dict[str, Any]:
    """The recorded options, problem files checked against their hashes."""
    values = dict(record.options)
    files = [str(f.check()) for f in record.problem_files]
    values["problems"] = files or None
    return values


def _resuming(args: argparse.Namespace, record: RunRecord) -> None:
    """Say which run a resume continues (unless ``--quiet``)."""
    if not args.quiet:
        print(
            f"ikbench: resuming the run recorded in {args.resume / RECORD_NAME} "
            f"({record.jobs} solves, started {record.created_utc}: {record.command})",
            file=sys.stderr,
        )


def settle_options(args: argparse.Namespace) -> Settled:
    """Fill ``args``' recorded options that were not given: from the record of the
    ``--resume`` directory, else their defaults; warn about given options that differ from
    the record (:attr:`Settled.job_changes`, :attr:`Settled.row_changes`). Loads the
    recorded plugins.

    Raises:
        RecordError: the record cannot be read, or a recorded problem file changed.
    """
    given = given_options(args)
    settled = Settled(args.resume)
    values = dict(DEFAULTS)
    if args.resume is not None:
        settled.record = RunRecord.read(args.resume)
        if settled.record is None:
            _warn(
                f"{args.resume} has no {RECORD_NAME} (a run of an ikbench that did not "
                "record its selection): the jobs come from this command line alone; give "
                "the original run's options"
            )
        else:
            _resuming(args, settled.record)
            values.update(_recorded_values(settled.record))
            settled.job_changes, settled.row_changes = settled.record.differences(given)
    values.update(given)
    for dest, value in values.items():
        setattr(args, dest, [Path(p) for p in value] if dest == "problems" and value else value)
    load_plugins(args.plugin or ())
    return settled


def record_options(args: argparse.Namespace, chosen: Selection) -> dict[str, Any]:
    """The options to record for a new run: every recorded option as settled, the suites
    resolved (so that a later default does not change the run)."""
    values = {o.dest: _json_value(getattr(args, o.dest)) for o in RUN_OPTIONS}
    values["suite"] = chosen.suite_names
    values["plugin"] = [plugin_spec(p) for p in args.plugin] if args.plugin else None
    return values


def confirm_jobs(
    settled: Settled, args: argparse.Namespace, jobs: Sequence[Job]
) -> RunRecord | None:
    """A new run: write its record into ``args.out`` and return it. A resume: check that
    ``jobs`` are the recorded run's and return its record (None: the run has none).

    Raises:
        RecordError: the resume's jobs differ from the recorded ones (naming the options
            that differ, with both values).
    """
    keys = [job.key for job in jobs]
    if settled.resume is not None:
        if settled.record is not None and jobs_digest(keys) != settled.record.digest:
            raise RecordError(_job_set_message(settled, len(keys)))
        for change in settled.row_changes:
            _warn(f"--resume {settled.resume}: {change}; the run goes on with the value given")
        return settled.record
    chosen = Selection(suites=args.suite, files=tuple(args.problems or ()))
    command = " ".join(["ikbench", *sys.argv[1:]])
    record = RunRecord.new(record_options(args, chosen), keys, command)
    record.write(args.out)
    return record


def _job_set_message(settled: Settled, planned: int) -> str:
    """Why a resume is refused: the options that differ, else what changed."""
    record, where = settled.record, Path(settled.resume or ".") / RECORD_NAME
    assert record is not None
    if settled.job_changes:
        return (
            f"--resume {settled.resume}: the selection differs from the run's, recorded in "
            f"{where}: {'; '.join(map(str, settled.job_changes))}. Resume without these options to "
            "complete the recorded run, or start a new run with another --out"
        )
    return (
        f"--resume {settled.resume}: the recorded selection ({where}) now gives other jobs "
        f"({planned} against {record.jobs} when the run started): this ikbench builds its "
        "suites or methods differently; start a new run with another --out"
    )


def run_is_complete(settled: Settled, jobs: Sequence[Job], *, retry_errors: bool) -> bool:
    """Whether a resume has nothing to do: its run finished (its ``run.json`` names the
    record) and every job has a row (with ``retry_errors``, none of them an error)."""
    out, record = settled.resume, settled.record
    if out is None or record is None or not _finished(out, record):
        return False
    if record.options.get("no_reference") and _asks_for_references(settled):
        return False  # a run made with --no-reference, resumed with --reference
    stored = {
        row_key(row)
        for row in read_rows(out / STORE_NAME)
        if not (retry_errors and row.get("status") == Status.ERROR)
    }
    return all(job.key in stored for job in jobs)


def _asks_for_references(settled: Settled) -> bool:
    """Whether the resume's ``--reference`` overrides a recorded ``--no-reference``."""
    return any(change.flag == "--no-reference" for change in settled.row_changes)


def _finished(out: Path, record: RunRecord) -> bool:
    """Whether ``out/run.json`` was written by the run of ``record``."""
    try:
        meta = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return meta.get("selection_id") == record.selection_id
