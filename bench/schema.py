"""The declared columns of a result row: name, type, unit and meaning of each.

One row is one solve. The row builder (:mod:`ikbench.bench.run.rows`) makes rows of these
columns, the store (:mod:`ikbench.bench.run.store`) types the rows it reads back by them,
and the one writer and reader of ``results.csv`` (:mod:`ikbench.bench.results`) format and
parse cells by them; the column table of ``docs/reports.md`` is generated from
:data:`COLUMNS` (``python -m ikbench.bench.schema --write docs/reports.md``) and a test
checks it.

A name may be a pattern: ``{L}`` stands for a priority level (0, 1, ...), ``{i}`` for a
target index and ``{name}`` for a method parameter's name. Columns are declared in the
file's order, group by group (:data:`GROUPS`).

Types (:attr:`Column.dtype`), as a row holds them in memory and in ``results.jsonl``, and
as :func:`ikbench.bench.results.read_results` gives them back:

* ``text``, ``int``, ``float``, ``bool``: one value (a missing ``int`` is ``<NA>`` in a frame);
* ``words``, ``ints``: a tuple of text or of integers (space-separated in the CSV);
* ``vector``, ``int_vector``: a 1-D numpy array of floats or of integers (space-separated in
  the CSV, floats to :attr:`Column.digits` significant digits; the row builder rounds to the
  same digits, so that a row in memory equals the row read back from either file);
* ``param``: the parameter's value (number, bool or text; None for other methods' rows);
* ``mapping``: ``{name: version}``, in memory and ``results.jsonl`` only (not a CSV column).

This module imports nothing of ikbench: the report and the results reader may use it.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

DTYPES = (
    "text",
    "int",
    "float",
    "bool",
    "words",
    "ints",
    "vector",
    "int_vector",
    "param",
    "mapping",
)
_PLACEHOLDERS = {"{L}": r"(?P<n>\d+)", "{i}": r"(?P<n>\d+)", "{name}": r"(?P<p>\w+)"}


@dataclass(frozen=True)
class Column:
    """One declared column (or a family of columns, when :attr:`name` is a pattern).

    Attributes:
        name: Column name, or a pattern with ``{L}`` (level), ``{i}`` (target) or
            ``{name}`` (parameter).
        dtype: One of :data:`DTYPES`.
        unit: Unit of the values (``–`` for none, ``energy unit`` for the problem's).
        description: What the column holds.
        group: The group of columns it belongs to (:data:`GROUPS`).
        timing: Measured by a clock: the only columns two runs of a suite may differ in.
        digits: Significant digits of a ``vector``'s numbers in the CSV.
        csv: Whether ``results.csv`` holds it (``environment`` lives in ``results.jsonl``
            and ``run.json`` only; ``versions`` only in older files).
    """

    name: str
    dtype: str
    unit: str
    description: str
    group: str = ""
    timing: bool = False
    digits: int = 12
    csv: bool = True

    @cached_property
    def pattern(self) -> re.Pattern[str]:
        """The full-match pattern of the names this column stands for."""
        text = re.escape(self.name)
        for placeholder, regex in _PLACEHOLDERS.items():
            text = text.replace(re.escape(placeholder), regex)
        return re.compile(text)


_OPTIONAL_FIELDS = ("timing", "digits", "csv")


def _group(title: str, *columns: tuple[Any, ...]) -> list[Column]:
    """The columns of one group: (name, dtype, unit, description[, timing, digits, csv])."""
    made = []
    for name, dtype, unit, description, *rest in columns:
        options = dict(zip(_OPTIONAL_FIELDS, rest, strict=False))
        made.append(Column(name, dtype, unit, description, title, **options))
    return made


_LEVEL = "level L"
_TARGET = "target i"

COLUMNS: tuple[Column, ...] = (
    *_group(
        "identity",
        ("problem_id", "text", "–", "unique id, `family/name` (e.g. `paper/test1`)"),
        ("problem_hash", "text", "–",
         "SHA-256 (16 hex digits) of everything that defines the problem numerically"),
        ("suite", "text", "–", "suite the problem came from (`--suite`)"),
        ("family", "text", "–", "problem family (`paper`, `reachable`, `conflict`, ...)"),
        ("robot", "text", "–", "robot name (`paper9`, `panda`, ...)"),
        ("dof", "int", "–", "number of joint coordinates"),
        ("length_unit", "text", "–", "the robot's own length unit (`mm` or `m`)"),
        ("n_levels", "int", "–", "number of priority levels"),
        ("n_targets", "int", "–", "number of targets"),
        ("tags", "words", "–", "labels (`singular`, `unreachable`, ...)"),
        ("seed", "int", "–",
         "seed of the generator that made the problem (empty for fixed problems)"),
    ),
    *_group(
        "stopping rule",
        ("stop_energy_tol", "float", "energy unit",
         "the shared convergence rule: each level of `stop_levels` has energy < this "
         "(empty: no energy criterion; the paper's V1 < 0.1)"),
        ("stop_position_tol_mm", "float", "mm",
         "... and every target of those levels a position error ≤ this (empty: none)"),
        ("stop_orientation_tol_deg", "float", "deg",
         "... and an orientation error ≤ this (empty: none)"),
        ("stop_levels", "ints", "–", "the levels the rule applies to (e.g. `0 1`)"),
        ("max_iter", "int", "iterations", "cap on configuration updates"),
    ),
    *_group(
        "method",
        ("method", "text", "–", "registered method name"),
        ("method_label", "text", "–",
         "the variant's label (name, plus the parameters the user set)"),
        ("param_{name}", "param", "as declared",
         "the value of each of the method's parameters (empty for other methods' rows)"),
        ("non_default_params", "words", "–",
         "the parameters whose value differs from the method's declared default "
         "(empty: the default variant)"),
        ("solver_split", "text", "–",
         "how the harness set the method up (`ikbench list`): `prepared` (prepared once per "
         "method variant, structure and worker process, outside the timer; each start a "
         "query) or `per-solve` (the method's `prepare(problem)` before every start, outside "
         "the timer, then its `solve(problem)`); empty for a method the worker did not know"),
    ),
    *_group(
        "outcome",
        ("status", "text", "–",
         "harness verdict: `converged` only when the common evaluator agrees; else "
         "`unverified` (the method claimed convergence), `max_iter`, `diverged`, `timeout`, "
         "`error`, or `not_applicable` (outside the method's declared capabilities, e.g. a "
         "floating base; not solved, not timed, counted apart from failures)"),
        ("method_status", "text", "–", "what the method itself reported"),
        ("verified", "bool", "–",
         "the problem's stopping rule holds at the final q (common evaluator, fresh "
         "Pinocchio data) and q is within the joint limits (`limit_violation` ≤ 1e-6)"),
        ("meets_ikbench_tol", "bool", "–",
         "every target of the rule's levels within 0.1 mm and 0.01°"),
        ("meets_tracik_tol", "bool", "–",
         "every target of the rule's levels within 1e-5 m and 1e-5 rad on every Cartesian "
         "component (TRAC-IK's test)"),
        ("message", "text", "–", "the method's or harness's message (errors)"),
        ("iterations", "int", "iterations", "configuration updates done"),
        ("wall_time_s", "float", "s",
         "wall time of the solve call alone; with restarts, summed over every start; with "
         "timing runs, their median", True),
        ("time_per_iter_s", "float", "s",
         "`wall_time_s / iterations` (NaN for 0 iterations)", True),
        ("prepare_time_s", "float", "s",
         "set-up outside the timer, summed over the starts (timing runs excluded): building "
         "the prepared solver when this job was the first of its method variant and "
         "structure in its worker process (0 when it reused one), plus a `per-solve` "
         "method's `prepare(problem)` before each start; NaN when nothing was solved "
         "(`not_applicable`, a method that could not be built, a timeout, a dead worker)",
         True),
        ("floor_time_per_iter_s", "float", "s",
         "the Pinocchio floor of an iteration on this robot and these target frames (FK, "
         "joint Jacobians, each target's placement and world-aligned Jacobian), measured in "
         "the worker process beside the solve, once per process and frame set, after the "
         "timer", True),
        ("restarts", "int", "–",
         "starts after the first (`--restarts`, `--budget-ms`); the row is the verified "
         "start's, else the best one's (lowest energies, level by level)"),
        ("time_to_success_s", "float", "s",
         "solve time until the verified start ended, starts before it included (NaN: no "
         "success); one run at a budget gives the rate at every smaller budget", True),
        ("budget_ms", "float", "ms",
         "the query's solve-time budget (NaN: none); checked between starts"),
        ("max_restarts", "int", "–", "the restart allowance (`--restarts`)"),
        ("timing_runs", "int", "–",
         "times the whole query was run for its timing (`--repeat`; only queries under "
         "10 ms)", True),
        ("wall_time_spread_s", "float", "s", "max − min of the timing runs' totals", True),
        ("limit_violation", "float", "rad (length unit for prismatic joints)",
         "largest excursion beyond a joint limit at the final q (0 inside; a wrapping "
         "joint's angle taken modulo 2π into its range first)"),
        ("q_dist_rad", "float", "rad",
         "‖difference(q0, q_final)‖₂ (Pinocchio's `difference`: the tangent distance on a "
         "manifold)"),
        ("negative_gap", "bool", "–",
         "verified with some level's gap below −2 slack: a defect of the reference "
         "(docs/problems.md)"),
    ),
    *_group(
        _LEVEL,
        ("energy_l{L}", "float", "energy unit", "final unscaled spring energy of level L (Eq. 20)"),
        ("pos_err_mm_l{L}", "float", "mm", "final position error, max over level L's targets"),
        ("rot_err_deg_l{L}", "float", "deg",
         "final orientation error, max over level L's targets (0 for position-only targets)"),
        ("energy_ref_l{L}", "float", "energy unit",
         "best known energy of level L (e.g. V1* = 20000 mm² of `paper/singular`; "
         "docs/problems.md)"),
        ("energy_gap_l{L}", "float", "energy unit",
         "`energy_l{L} − energy_ref_l{L}` (the optimality gap; NaN without reference)"),
        ("energy_ref_source_l{L}", "text", "–",
         "where `energy_ref_l{L}` comes from: `known`, `scipy`, `polished:<label>`, "
         "`failed: <error>`, or empty"),
    ),
    *_group(
        _TARGET,
        ("t{i}_frame", "text", "–", "frame of target i"),
        ("t{i}_target_mm", "vector", "mm",
         "desired position of target i, `x y z` in the world frame"),
        ("t{i}_level", "int", "–", "priority level of target i"),
        ("t{i}_pos_err_mm", "float", "mm", "final position error of target i"),
        ("t{i}_rot_err_deg", "float", "deg",
         "final orientation error of target i (NaN for position-only targets)"),
    ),
    *_group(
        "configurations",
        ("q0_rad", "vector", "rad", "initial configuration"),
        ("q_final_rad", "vector", "rad", "final configuration"),
        ("posture_parents", "int_vector", "–",
         "for the recorded postures: the parent joint of each point (−1: the root)"),
        ("posture_q0_mm", "vector", "mm",
         "world `x y z` of every joint origin, then of every target's frame, at q0 (suites "
         "that record traces: `paper`)"),
        ("posture_final_mm", "vector", "mm",
         "the same points at the final q (suites that record traces: `paper`)"),
    ),
    *_group(
        "traces",
        ("trace_energy_l{L}", "vector", "energy unit",
         "energy of level L at q_0 ... q_iterations (suites that record traces: `paper`; "
         "in `traces.csv.gz`, not in results.csv)", False, 6),
    ),
    *_group(
        "environment",
        ("env_id", "text", "–",
         "the environment that produced the row: 12 hex digits of the SHA-256 of its sorted "
         "`name=version` items joined by `;` (ikbench, pin, numpy, scipy, numba, "
         "example-robot-data and Python, plus the distributions the method declares); "
         "`run.json`'s `environments` maps it to the versions"),
        ("environment", "mapping", "–",
         "the row's `{name: version}` (in memory and `results.jsonl` only; `run.json` "
         "keeps it under `environments`)", False, 12, False),
        ("versions", "text", "–",
         "older files only: `name=version;...` of the libraries, repeated in every row; "
         "still read (it gets the `env_id` of its text)", False, 12, False),
    ),
)  # fmt: skip

GROUPS: tuple[str, ...] = tuple(dict.fromkeys(column.group for column in COLUMNS))
_ORDER = {column.name: position for position, column in enumerate(COLUMNS)}


@lru_cache(maxsize=4096)
def column_of(name: str) -> Column | None:
    """The declared column ``name`` is (or matches the pattern of); None if undeclared
    (remembered per name: every row asks for the same few)."""
    return next((column for column in COLUMNS if column.pattern.fullmatch(name)), None)


def dtype_of(name: str) -> str | None:
    """The declared type of column ``name`` (None: undeclared)."""
    column = column_of(name)
    return None if column is None else column.dtype


TIMING_COLUMNS: tuple[str, ...] = tuple(column.name for column in COLUMNS if column.timing)


def order_key(position: int, name: str) -> tuple[int, int, str, int]:
    """Sort key of column ``name`` (at ``position`` among its columns) in the file's order:
    group, level or target index, parameter name, place in the group; undeclared columns
    follow, in their order."""
    column = column_of(name)
    if column is None:
        return len(COLUMNS), 0, "", position
    match = column.pattern.fullmatch(name)
    fields = match.groupdict() if match else {}
    group = GROUPS.index(column.group)
    return group, int(fields.get("n") or 0), fields.get("p") or "", _ORDER[column.name]


def markdown_table() -> str:
    """The column table of ``docs/reports.md``: one line per declared column."""
    lines = ["| column | type | unit | meaning |", "| --- | --- | --- | --- |"]
    for column in COLUMNS:
        lines.append(f"| `{column.name}` | {column.dtype} | {column.unit} | {column.description} |")
    return "\n".join(lines)


TABLE_BEGIN = (
    "<!-- columns: generated by python -m ikbench.bench.schema --write docs/reports.md -->"
)
TABLE_END = "<!-- end of columns -->"


def with_table(document: str) -> str:
    """``document`` with the text between :data:`TABLE_BEGIN` and :data:`TABLE_END`
    replaced by :func:`markdown_table`.

    Raises:
        ValueError: the document lacks the markers.
    """
    head, begin, rest = document.partition(TABLE_BEGIN)
    _, end, tail = rest.partition(TABLE_END)
    if not begin or not end:
        raise ValueError(f"the document has no {TABLE_BEGIN!r} ... {TABLE_END!r} markers")
    return f"{head}{TABLE_BEGIN}\n{markdown_table()}\n{TABLE_END}{tail}"


def main(argv: list[str]) -> int:
    """Print the column table, or with ``--write FILE`` replace it in FILE."""
    if len(argv) == 2 and argv[0] == "--write":
        path = Path(argv[1])
        path.write_text(with_table(path.read_text()))
        return 0
    print(markdown_table())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
