"""The run's selection, recorded in its directory before any solve: ``selection.json``.

``ikbench run`` writes the options that decide which jobs a run has and what their rows
hold (suites, robots, count, seed, size, methods, problem files with their SHA-256,
budget, restarts, repeat, time limit, plugins, ``--no-reference``), the number of jobs and
a digest of their keys, so that ``--resume DIR`` alone continues exactly that run. The
file is written atomically (a temporary file renamed over it) and carries a format
version; ``run.json`` names the record it completed by its ``selection_id``.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import tempfile
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ikbench.bench.run.job import SolveKey
from ikbench.problems.exceptions import IkBenchError

RECORD_NAME = "selection.json"
RECORD_FORMAT = 1


class RecordError(IkBenchError):
    """The recorded selection cannot be read, or a resume does not match it."""


@dataclass(frozen=True)
class RunOption:
    """One recorded option of ``ikbench run``.

    Attributes:
        dest: Its attribute in the parsed arguments.
        flag: Its command-line spelling.
        jobs: Whether it changes the set of jobs (else only what their rows hold).
        default: Its value when not given.
    """

    dest: str
    flag: str
    jobs: bool
    default: Any = None

    def shown(self, value: Any) -> str:
        """``value`` as a user would read it in a message."""
        if value is None or value is False or value == []:
            return "not given"
        if value is True:
            return "given"
        if isinstance(value, list):
            return ", ".join(map(str, value))
        return str(value)


RUN_OPTIONS: tuple[RunOption, ...] = (
    RunOption("suite", "--suite", jobs=True),
    RunOption("robot", "--robot", jobs=True),
    RunOption("count", "--count", jobs=True),
    RunOption("seed", "--seed", jobs=True),
    RunOption("size", "--size", jobs=True),
    RunOption("method", "--method", jobs=True),
    RunOption("problems", "--problems", jobs=True),
    RunOption("budget_ms", "--budget-ms", jobs=True),
    RunOption("restarts", "--restarts", jobs=True, default=0),
    RunOption("repeat", "--repeat", jobs=False),
    RunOption("time_limit", "--time-limit", jobs=False),
    RunOption("plugin", "--plugin", jobs=False),
    RunOption("no_reference", "--no-reference", jobs=False, default=False),
)
UNORDERED = frozenset({"suite", "robot", "method", "problems", "plugin"})


def comparable(dest: str, value: Any) -> Any:
    """``value`` of option ``dest`` in a form where equal selections compare equal (the
    order of repeated options aside)."""
    if value is None:
        return None
    if dest == "problems":
        value = [str(Path(p).resolve()) for p in value]
    elif dest == "plugin":
        value = [plugin_spec(p) for p in value]
    if dest in UNORDERED:
        return sorted(map(str, value))
    return value


def plugin_spec(spec: str) -> str:
    """A plugin as recorded: a ``.py`` path made absolute, a module name as given."""
    return str(Path(spec).resolve()) if spec.endswith(".py") else spec


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes.

    Raises:
        RecordError: the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise RecordError(f"--problems {path}: cannot read it ({exc.strerror or exc})") from None


def jobs_digest(keys: Iterable[SolveKey]) -> str:
    """SHA-256 (first 16 hex digits) of a set of job keys, whatever their order."""
    text = json.dumps(sorted(list(key) for key in keys))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Difference:
    """An option given to a resume with another value than the recorded run's.

    Attributes:
        flag: The option, e.g. ``--count``.
        given: Its value on the resume's command line, as shown to users.
        recorded: Its value in the record, as shown to users.
    """

    flag: str
    given: str
    recorded: str

    def __str__(self) -> str:
        return f"{self.flag} {self.given} (recorded: {self.recorded})"


@dataclass(frozen=True)
class ProblemFile:
    """A problem file of the run.

    Attributes:
        path: As given on the command line (the suite label of its problems uses it).
        resolved: Its absolute path when the run started.
        sha256: SHA-256 of its bytes then.
    """

    path: str
    resolved: str
    sha256: str

    @classmethod
    def of(cls, path: Path) -> ProblemFile:
        """The record of ``path`` as it is now."""
        return cls(str(path), str(Path(path).resolve()), file_sha256(path))

    def check(self) -> Path:
        """The path to read it from now (as given if that is still the same file).

        Raises:
            RecordError: the file is gone or its content changed since the run started.
        """
        now = file_sha256(Path(self.resolved))
        if now != self.sha256:
            raise RecordError(
                f"--problems {self.path}: the file changed since the run started "
                f"(sha256 {self.sha256[:12]}... recorded, {now[:12]}... now); its jobs "
                "would not be the run's: start a new run with another --out"
            )
        given = Path(self.path)
        return given if str(given.resolve()) == self.resolved else Path(self.resolved)


@dataclass(frozen=True)
class RunRecord:
    """What ``selection.json`` holds.

    Attributes:
        options: Value of every :data:`RUN_OPTIONS` entry, by ``dest`` (JSON values).
        problem_files: The ``--problems`` files with their hashes.
        jobs: Number of jobs of the run.
        digest: :func:`jobs_digest` of their keys.
        selection_id: Names this record (``run.json`` repeats it once the run completed).
        created_utc: When the run started.
        command: The command line that started it.
        format: Version of the file's layout.
    """

    options: dict[str, Any]
    problem_files: list[ProblemFile] = field(default_factory=list)
    jobs: int = 0
    digest: str = ""
    selection_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    created_utc: str = field(
        default_factory=lambda: dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    )
    command: str = ""
    format: int = RECORD_FORMAT

    @classmethod
    def new(cls, options: Mapping[str, Any], keys: Sequence[SolveKey], command: str) -> RunRecord:
        """The record of a run starting now with ``options`` and jobs of ``keys``."""
        files = [ProblemFile.of(Path(p)) for p in options.get("problems") or ()]
        return cls(dict(options), files, len(keys), jobs_digest(keys), command=command)

    def differences(self, given: Mapping[str, Any]) -> tuple[list[Difference], list[Difference]]:
        """The given options that differ from the recorded ones: those that change the
        jobs, and the others."""
        jobs: list[Difference] = []
        rows: list[Difference] = []
        for option in RUN_OPTIONS:
            if option.dest not in given:
                continue
            value, recorded = given[option.dest], self.recorded(option)
            if comparable(option.dest, value) != comparable(option.dest, recorded):
                difference = Difference(option.flag, option.shown(value), option.shown(recorded))
                (jobs if option.jobs else rows).append(difference)
        return jobs, rows

    def recorded(self, option: RunOption) -> Any:
        """The recorded value of ``option`` (problem files by their absolute paths)."""
        if option.dest == "problems":
            return [f.resolved for f in self.problem_files] or None
        return self.options.get(option.dest, option.default)

    def write(self, out_dir: Path) -> Path:
        """Write ``selection.json`` into ``out_dir`` atomically."""
        path = Path(out_dir) / RECORD_NAME
        text = json.dumps(asdict(self), indent=2) + "\n"
        with tempfile.NamedTemporaryFile("w", dir=out_dir, delete=False, suffix=".tmp") as tmp:
            tmp.write(text)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.replace(tmp.name, path)
        return path

    @classmethod
    def read(cls, out_dir: Path) -> RunRecord | None:
        """The record in ``out_dir``; None if it has none (a run of an older ikbench).

        Raises:
            RecordError: the file is not a record this ikbench reads.
        """
        path = Path(out_dir) / RECORD_NAME
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
            version = data.get("format")
            if version != RECORD_FORMAT:
                raise RecordError(
                    f"{path}: format {version!r}; this ikbench reads format {RECORD_FORMAT}"
                )
            data["problem_files"] = [ProblemFile(**f) for f in data.get("problem_files", [])]
            return cls(**data)
        except (json.JSONDecodeError, TypeError, AttributeError) as exc:
            raise RecordError(f"{path}: not a selection record ({exc})") from None
