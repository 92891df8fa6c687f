"""The result row of one solve (the columns declared in :mod:`ikbench.bench.schema`).

Vectors are numpy arrays and lists are tuples: they become text only where a file is
written (:mod:`ikbench.bench.results`). A vector is rounded to its column's significant
digits here, in the worker, so that the row in memory is the row either file gives back
(the reference pass polishes exactly the final configurations results.csv records).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Hashable, Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.bench import schema
from ikbench.bench.results import ENV_COLUMN, ENVIRONMENT, PARAM_PREFIX, environment_id
from ikbench.bench.run.job import Job
from ikbench.bench.run.metadata import environment
from ikbench.bench.run.rounding import rounded
from ikbench.methods import MethodVariant, UnknownMethodError, get_method_class
from ikbench.methods.framework.prepared import solver_split
from ikbench.problems import Evaluation, Problem, Result, Robot
from ikbench.problems.best_known import KNOWN_SOURCE
from ikbench.problems.evaluation import evaluation_structure
from ikbench.problems.stopping import ORIENTATION_TOL_DEG, POSITION_TOL_MM, TRACIK_AXIS_TOL
from ikbench.problems.structure_memo import LastStructure


def _nan_if_none(value: float | None, scale: float = 1.0) -> float:
    return math.nan if value is None else float(value) * scale


def posture_points(problem: Problem, q: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """World positions (robot length unit) of every joint origin, then of every target's
    frame, at ``q``, and the index of each point's parent joint (-1 for the root)."""
    model = problem.robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    fids = [problem.robot.frame_id(t.frame) for t in problem.targets]
    points = [data.oMi[j].translation for j in range(model.njoints)]
    points += [data.oMf[f].translation for f in fids]
    parents = [-1, *model.parents[1:], *(model.frames[f].parentJoint for f in fids)]
    return np.array(points), parents


def vector(name: str, values: Any) -> np.ndarray:
    """``values`` as column ``name`` holds them: floats to its significant digits (the
    numbers :func:`~ikbench.bench.results.significant` gives, in one compiled call)."""
    column = schema.column_of(name)
    return rounded(values, column.digits if column else 12)


def _traces(job: Job, result: Result) -> dict[str, Any]:
    """Per-iteration level energies and the initial and final postures (mm)."""
    problem, mm = job.problem, job.problem.robot.mm_per_unit
    row: dict[str, Any] = {}
    q_final = np.asarray(result.q, dtype=float)
    if np.all(np.isfinite(q_final)):
        initial, parents = posture_points(problem, np.asarray(job.problem_for_start.q0))
        row["posture_parents"] = np.array(parents, dtype=int)
        row["posture_q0_mm"] = vector("posture_q0_mm", initial * mm)
        final = posture_points(problem, q_final)[0] * mm
        row["posture_final_mm"] = vector("posture_final_mm", final)
    if result.level_energy_trace.size:
        for level in range(problem.n_levels):
            name = f"trace_energy_l{level}"
            row[name] = vector(name, result.level_energy_trace[:, level])
    return row


def tolerance_checks(problem: Problem, evaluation: Evaluation) -> dict[str, bool]:
    """Whether every target of the stopping rule's levels is within ikbench's tolerance
    (0.1 mm, 0.01 deg) and within TRAC-IK's (1e-5 m and rad on every error component)."""
    return _tolerance_checks(row_layout(problem), evaluation)


def _tolerance_checks(layout: RowLayout, evaluation: Evaluation) -> dict[str, bool]:
    ikbench, tracik = _tolerance_flags(layout, evaluation)
    return {"meets_ikbench_tol": ikbench, "meets_tracik_tol": tracik}


def _tolerance_flags(layout: RowLayout, evaluation: Evaluation) -> tuple[bool, bool]:
    """(``meets_ikbench_tol``, ``meets_tracik_tol``) of :func:`tolerance_checks`."""
    mm = layout.mm
    position = evaluation.target_position_error.tolist()
    angle = evaluation.target_orientation_error_deg.tolist()
    position_axis = evaluation.target_position_axis_error.tolist()
    angle_axis = evaluation.target_orientation_axis_error_rad.tolist()
    ikbench = tracik = True
    for i in layout.rule_targets:
        ikbench = (
            ikbench and position[i] * mm <= POSITION_TOL_MM and angle[i] <= ORIENTATION_TOL_DEG
        )
        tracik = (
            tracik
            and position_axis[i] * mm / 1000.0 <= TRACIK_AXIS_TOL
            and angle_axis[i] <= TRACIK_AXIS_TOL
        )
    return ikbench, tracik


def _largest(values: list[float], indices: tuple[int, ...]) -> float:
    """The largest of ``values`` at ``indices`` as numpy's ``max`` gives it (NaN if one is
    NaN), NaN for none; in Python floats, for the one or few targets of a level."""
    if len(indices) == 1:
        return values[indices[0]]
    picked = [values[i] for i in indices]
    if not picked or any(math.isnan(v) for v in picked):
        return math.nan
    return max(picked)


def attempt_columns(
    job: Job, restarts: int, time_to_success_s: float, run_times_s: list[float]
) -> dict[str, Any]:
    """The restart and timing columns: restarts used, solve time until the verified start
    ended (NaN: no success), the budget and restart allowance, the timing runs and their
    spread (max - min, s)."""
    budget = job.attempts.budget_s
    return {
        "restarts": restarts,
        "time_to_success_s": time_to_success_s,
        "budget_ms": math.nan if budget is None else budget * 1e3,
        "max_restarts": job.attempts.restarts,
        "timing_runs": len(run_times_s),
        "wall_time_spread_s": max(run_times_s) - min(run_times_s),
    }


@dataclass(frozen=True)
class RowLayout:
    """What the rows of one problem structure share (robot, target frames and levels,
    which targets are position-only, the stopping rule's levels): built once per structure
    in each process (:func:`row_layout`).

    Attributes:
        robot_columns: ``robot``, ``dof``, ``length_unit``, ``n_levels``, ``n_targets``.
        mm: Millimetres per robot length unit.
        rule_targets: The targets on the stopping rule's levels (indices).
        level_targets: Per level, the indices of its targets (a tuple of ints).
        level_names: Per level, its columns' names (energy, errors, reference energy, gap,
            reference source).
        target_names: Per target, its columns' names (frame, target, level, errors).
        target_frames: Per target, its frame.
        target_levels: Per target, its level.
        has_orientation: Per target, whether it has an orientation.
    """

    robot_columns: dict[str, Any]
    mm: float
    rule_targets: tuple[int, ...]
    level_targets: tuple[tuple[int, ...], ...]
    level_names: tuple[tuple[str, ...], ...]
    target_names: tuple[tuple[str, ...], ...]
    target_frames: tuple[str, ...]
    target_levels: tuple[int, ...]
    has_orientation: tuple[bool, ...]

    @classmethod
    def of(cls, problem: Problem) -> RowLayout:
        """The layout of ``problem``'s structure."""
        robot, targets = problem.robot, problem.targets
        target_level = np.array([t.level for t in targets])
        levels = set(problem.stopping.levels)
        return cls(
            robot_columns={
                "robot": robot.name,
                "dof": robot.nv,
                "length_unit": robot.length_unit,
                "n_levels": problem.n_levels,
                "n_targets": len(targets),
            },
            mm=robot.mm_per_unit,
            rule_targets=tuple(i for i, t in enumerate(targets) if t.level in levels),
            level_targets=tuple(
                tuple(np.flatnonzero(target_level == level).tolist())
                for level in range(problem.n_levels)
            ),
            level_names=tuple(
                tuple(
                    f"{name}_l{level}"
                    for name in (
                        "energy",
                        "pos_err_mm",
                        "rot_err_deg",
                        "energy_ref",
                        "energy_gap",
                        "energy_ref_source",
                    )
                )
                for level in range(problem.n_levels)
            ),
            target_names=tuple(
                tuple(
                    f"t{i}_{name}"
                    for name in ("frame", "target_mm", "level", "pos_err_mm", "rot_err_deg")
                )
                for i in range(len(targets))
            ),
            target_frames=tuple(t.frame for t in targets),
            target_levels=tuple(t.level for t in targets),
            has_orientation=tuple(t.has_orientation for t in targets),
        )


_LAYOUTS: weakref.WeakKeyDictionary[Robot, dict[Hashable, RowLayout]] = weakref.WeakKeyDictionary()


_LAST_LAYOUT: LastStructure[RowLayout] = LastStructure()  # the layout last asked for


def row_layout(problem: Problem) -> RowLayout:
    """This process's :class:`RowLayout` of ``problem``'s structure (kept while its robot
    lives; the one last asked for found without the look-up)."""
    layout = _LAST_LAYOUT.get(problem)
    return _LAST_LAYOUT.keep(problem, _layout_of(problem)) if layout is None else layout


def _layout_of(problem: Problem) -> RowLayout:
    layouts = _LAYOUTS.setdefault(problem.robot, {})
    key = evaluation_structure(problem)
    layout = layouts.get(key)
    if layout is None:
        layout = layouts[key] = RowLayout.of(problem)
    return layout


@dataclass(frozen=True)
class ProblemColumns:
    """What the rows of one problem in one suite share, whichever method solves it: the
    columns before the method's (:attr:`head`), each level's reference energy and its
    source, each target's desired position (mm); built once per problem object and suite
    in each process (:func:`problem_columns`)."""

    head: dict[str, Any]
    references: tuple[tuple[float, str, float | None], ...]  # (energy_ref, source, ref)
    target_mm: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, problem: Problem, suite: str, layout: RowLayout) -> ProblemColumns:
        """The columns of ``problem`` in ``suite`` (empty: its family)."""
        rule, mm = problem.stopping, layout.mm
        head = {
            "problem_id": problem.id,
            "problem_hash": problem.content_hash(),
            "suite": suite or problem.family,
            "family": problem.family,
            **layout.robot_columns,
            "tags": tuple(str(tag) for tag in problem.tags),
            "seed": problem.seed if problem.seed is not None else "",
            "stop_energy_tol": _nan_if_none(rule.energy_tol),
            "stop_position_tol_mm": _nan_if_none(rule.position_tol, mm),
            "stop_orientation_tol_deg": _nan_if_none(rule.orientation_tol_deg),
            "stop_levels": tuple(int(level) for level in rule.levels),
            "max_iter": problem.max_iter,
        }
        references = problem.reference_level_energy or (None,) * problem.n_levels
        return cls(
            head,
            tuple(
                (_nan_if_none(reference), "" if reference is None else KNOWN_SOURCE, reference)
                for reference in references
            ),
            tuple(
                _frozen(vector(f"t{i}_target_mm", np.asarray(t.position) * mm))
                for i, t in enumerate(problem.targets)
            ),
        )


def _frozen(values: np.ndarray) -> np.ndarray:
    """``values`` made read-only: the rows of every method on a problem share the array."""
    values.flags.writeable = False
    return values


_PROBLEMS: weakref.WeakKeyDictionary[Problem, dict[str, ProblemColumns]] = (
    weakref.WeakKeyDictionary()
)
_STARTS: weakref.WeakKeyDictionary[Problem, np.ndarray] = weakref.WeakKeyDictionary()


def problem_columns(job: Job, layout: RowLayout) -> ProblemColumns:
    """This process's :class:`ProblemColumns` of the job's problem and suite (kept while
    the problem object lives: the jobs of every method on one problem share them)."""
    by_suite = _PROBLEMS.setdefault(job.problem, {})
    columns = by_suite.get(job.suite)
    if columns is None:
        columns = by_suite[job.suite] = ProblemColumns.of(job.problem, job.suite, layout)
    return columns


def start_column(problem: Problem) -> np.ndarray:
    """``q0_rad`` of a start's problem (kept while the problem object lives)."""
    q0 = _STARTS.get(problem)
    if q0 is None:
        q0 = _STARTS[problem] = _frozen(vector("q0_rad", problem.q0))
    return q0


def build_row(
    job: Job, result: Result, evaluation: Evaluation, wall_time_s: float, status: str
) -> dict[str, Any]:
    """The row of one solve. Lengths are converted to mm, angles to degrees.

    The row is a copy of its structure's and method variant's :func:`row_template` (every
    column in its place, the shared values in it) with the problem's and the solve's values
    written in: the same dict, keys in the same order, as :func:`build_row_by_columns`
    makes column by column (measured warm on 32 Panda ``pose`` rows of spring_zeta:
    10.1-10.6 -> 8.0-8.3 us a row, five paired timings). A job that keeps traces, whose
    columns depend on the solve, is built column by column.
    """
    if job.record_traces:
        return build_row_by_columns(job, result, evaluation, wall_time_s, status)
    problem = job.problem
    layout = row_layout(problem)
    shared = problem_columns(job, layout)
    method = variant_columns(job.variant)
    iterations = int(result.iterations)
    converged = bool(evaluation.converged)
    row = row_template(layout, method, shared).copy()
    row.update(shared.head)
    row["status"] = status
    row["method_status"] = str(result.status)
    row["verified"] = converged
    row["meets_ikbench_tol"], row["meets_tracik_tol"] = _tolerance_flags(layout, evaluation)
    row["message"] = result.message
    row["iterations"] = iterations
    row["wall_time_s"] = wall_time_s
    row["time_per_iter_s"] = wall_time_s / iterations if iterations > 0 else math.nan
    row["time_to_success_s"] = wall_time_s if converged else math.nan
    budget = job.attempts.budget_s
    row["budget_ms"] = math.nan if budget is None else budget * 1e3
    row["max_restarts"] = job.attempts.restarts
    row["wall_time_spread_s"] = wall_time_s - wall_time_s  # max - min of the one run
    row["limit_violation"] = evaluation.limit_violation
    row["q_dist_rad"] = evaluation.q_distance
    _write_levels_and_targets(row, layout, shared, evaluation)
    row["q0_rad"] = start_column(job.problem_for_start)
    row["q_final_rad"] = vector("q_final_rad", result.q)
    row[ENVIRONMENT] = dict(method.environment[ENVIRONMENT])  # each row its own copy
    return row


def _write_levels_and_targets(
    row: dict[str, Any], layout: RowLayout, shared: ProblemColumns, evaluation: Evaluation
) -> None:
    """Write each level's columns (energy, its largest errors, reference energy, gap and
    the reference's source), then each target's (frame, desired position, level, errors),
    in that order; lengths in mm, angles in degrees."""
    mm = layout.mm
    position_errors = evaluation.target_position_error.tolist()
    orientation_errors = evaluation.target_orientation_error_deg.tolist()
    level_energy = evaluation.level_energy.tolist()
    for level, names in enumerate(layout.level_names):
        targets = layout.level_targets[level]
        energy = level_energy[level]
        reference_column, source, reference = shared.references[level]
        row[names[0]] = energy
        row[names[1]] = _largest(position_errors, targets) * mm
        row[names[2]] = _largest(orientation_errors, targets)
        row[names[3]] = reference_column
        row[names[4]] = math.nan if reference is None else energy - reference
        row[names[5]] = source
    has_orientation = layout.has_orientation
    for i, names in enumerate(layout.target_names):
        row[names[0]] = layout.target_frames[i]
        row[names[1]] = shared.target_mm[i]
        row[names[2]] = layout.target_levels[i]
        row[names[3]] = position_errors[i] * mm
        row[names[4]] = orientation_errors[i] if has_orientation[i] else math.nan


_TEMPLATES: dict[tuple[int, int], tuple[RowLayout, VariantColumns, dict[str, Any]]] = {}
TEMPLATES_KEPT = 1024  # row templates kept per process (all forgotten beyond)
_LAST_TEMPLATE: list[Any] = [None, None, None]  # the layout, method columns and template last


def row_template(
    layout: RowLayout, method: VariantColumns, shared: ProblemColumns
) -> dict[str, Any]:
    """The columns of the rows of ``layout``'s structure and ``method``'s variant, in the
    order :func:`build_row_by_columns` gives them, holding what those rows share (robot,
    method identity, target frames and levels, environment id, the constant columns of a
    single start) and None where each row writes its own value (``shared``: a problem of
    the structure, for the names of its columns). Kept per layout and method columns
    object; read-only by convention (:func:`build_row` copies it)."""
    if _LAST_TEMPLATE[0] is layout and _LAST_TEMPLATE[1] is method:
        return _LAST_TEMPLATE[2]
    key = (id(layout), id(method))
    kept = _TEMPLATES.get(key)
    if kept is None or kept[0] is not layout or kept[1] is not method:
        if len(_TEMPLATES) >= TEMPLATES_KEPT:
            _TEMPLATES.clear()
        kept = _TEMPLATES[key] = (layout, method, _template_of(layout, method, shared))
    _LAST_TEMPLATE[:] = kept
    return kept[2]


def _template_of(
    layout: RowLayout, method: VariantColumns, shared: ProblemColumns
) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(shared.head)
    row.update(layout.robot_columns)
    row.update(method.identity)
    row.update(dict.fromkeys(_SOLVE_COLUMNS))
    row.update(prepare_time_s=math.nan, restarts=0, timing_runs=1, negative_gap=False)
    for names in layout.level_names:
        row.update(dict.fromkeys(names))
    for i, names in enumerate(layout.target_names):
        row[names[0]] = layout.target_frames[i]
        row[names[1]] = None
        row[names[2]] = layout.target_levels[i]
        row[names[3]] = row[names[4]] = None
    row["q0_rad"] = row["q_final_rad"] = None
    row.update(method.environment)
    return row


# the columns of a single start's row between the method's identity and the levels' (the
# order of build_row_by_columns)
_SOLVE_COLUMNS = (
    "status",
    "method_status",
    "verified",
    "meets_ikbench_tol",
    "meets_tracik_tol",
    "message",
    "iterations",
    "wall_time_s",
    "time_per_iter_s",
    "prepare_time_s",
    "restarts",
    "time_to_success_s",
    "budget_ms",
    "max_restarts",
    "timing_runs",
    "wall_time_spread_s",
    "limit_violation",
    "q_dist_rad",
    "negative_gap",
)


def build_row_by_columns(
    job: Job, result: Result, evaluation: Evaluation, wall_time_s: float, status: str
) -> dict[str, Any]:
    """:func:`build_row`, column by column (the rows that keep traces; the reference the
    template's rows are tested against)."""
    problem = job.problem
    layout = row_layout(problem)
    shared = problem_columns(job, layout)
    iterations = int(result.iterations)
    method = variant_columns(job.variant)
    converged = bool(evaluation.converged)
    row: dict[str, Any] = {
        **shared.head,
        **method.identity,
        "status": status,
        "method_status": str(result.status),
        "verified": converged,
        **_tolerance_checks(layout, evaluation),
        "message": result.message,
        "iterations": iterations,
        "wall_time_s": wall_time_s,
        "time_per_iter_s": wall_time_s / iterations if iterations > 0 else math.nan,
        "prepare_time_s": math.nan,  # set by the solve (bench/run/solve.py)
        **attempt_columns(job, 0, wall_time_s if converged else math.nan, [wall_time_s]),
        "limit_violation": evaluation.limit_violation,
        "q_dist_rad": evaluation.q_distance,
        "negative_gap": False,  # set by the reference pass (bench/run/reference_pass.py)
    }
    _write_levels_and_targets(row, layout, shared, evaluation)
    row["q0_rad"] = start_column(job.problem_for_start)
    row["q_final_rad"] = vector("q_final_rad", result.q)
    if job.record_traces:
        row |= _traces(job, result)
    row |= method.environment
    row[ENVIRONMENT] = dict(row[ENVIRONMENT])  # each row its own copy of the versions
    return row


@dataclass(frozen=True)
class VariantColumns:
    """The columns a method variant's rows share: ``method``, ``method_label``, its
    ``param_*``, ``non_default_params`` and the declared ``solver_split`` (:attr:`identity`),
    and its environment (:attr:`environment`, :func:`environment_columns`)."""

    identity: dict[str, Any]
    environment: dict[str, Any]

    @classmethod
    def of(cls, variant: MethodVariant) -> VariantColumns:
        """The columns of ``variant``."""
        identity = {
            "method": variant.name,
            "method_label": variant.label,
            **{PARAM_PREFIX + key: value for key, value in sorted(variant.params.items())},
            "non_default_params": tuple(str(name) for name in variant.non_default),
            "solver_split": declared_split(variant),
        }
        return cls(identity, environment_columns(variant))


_VARIANTS: dict[Hashable, VariantColumns] = {}
VARIANTS_KEPT = 4096  # variants' columns kept per process (all forgotten beyond)


def variant_columns(variant: MethodVariant) -> VariantColumns:
    """This process's :class:`VariantColumns` of ``variant``, kept by its method class
    (a method registered again under the same name is a new key) and parameter values;
    made afresh every time for a method this process does not know. The variant object
    last asked for is remembered too (the jobs of a run share their variant objects)."""
    last = _LAST_VARIANT.get("variant")
    if last is not None and last[0] is variant and last[1] is _registered_class(variant):
        return last[2]
    try:
        method_class = get_method_class(variant.name)
    except UnknownMethodError:
        return VariantColumns.of(variant)  # not kept
    key = (method_class, variant.name, _values_key(variant.params), _values_key(variant.overrides))
    columns = _VARIANTS.get(key)
    if columns is None:
        if len(_VARIANTS) >= VARIANTS_KEPT:
            _VARIANTS.clear()
        columns = _VARIANTS[key] = VariantColumns.of(variant)
    _LAST_VARIANT["variant"] = (variant, method_class, columns)
    return columns


_LAST_VARIANT: dict[str, tuple[MethodVariant, type, VariantColumns]] = {}


def warm_rows(jobs: Iterable[Job]) -> None:
    """Make the columns of the jobs' method variants now (their environment: the installed
    versions, which take about a second to look up in a fresh process) and load the
    rounding kernel (:mod:`~ikbench.bench.run.rounding`), so that the processes forked
    after this inherit them instead of each making or loading them again."""
    rounded(np.ones(1))
    for variant in {id(job.variant): job.variant for job in jobs}.values():
        try:
            variant_columns(variant)
        except Exception:  # a method's own hook failing: its rows say so, as before
            continue


def _registered_class(variant: MethodVariant) -> type | None:
    """The class registered under the variant's name now (None: none)."""
    try:
        return get_method_class(variant.name)
    except UnknownMethodError:
        return None


def declared_split(variant: MethodVariant) -> str:
    """The split the variant's method class declares (:func:`solver_split`: ``prepared``
    or ``per-solve``); empty for a method this process does not know. A solve replaces it by
    its solver's own."""
    try:
        return solver_split(get_method_class(variant.name))
    except UnknownMethodError:
        return ""


def environment_columns(variant: MethodVariant) -> dict[str, Any]:
    """The row's environment, ``{name: version}`` of the harness's distributions and those
    the variant's method declares (only the harness's for a method this process does not
    know), and its ``env_id``."""
    try:
        names = variant.distributions
    except UnknownMethodError:
        names = ()
    env_id, versions = _environment_of(tuple(names))
    return {ENV_COLUMN: env_id, ENVIRONMENT: dict(versions)}


@lru_cache(maxsize=256)
def _environment_of(names: tuple[str, ...]) -> tuple[str, dict[str, str]]:
    """(env_id, versions) of the harness's distributions and ``names`` (installed versions
    do not change while a process runs; each row gets a copy of the versions)."""
    versions = dict(environment(names))
    return environment_id(versions), versions


def _values_key(values: Mapping[str, Any]) -> tuple:
    """Parameter values as a hashable key: name, type and ``repr`` of each value (``repr``
    tells apart what ``==`` does not: 1 and 1.0 inside a tuple, 0.0 and -0.0, a list and
    the string of its text)."""
    return tuple((name, type(value), repr(value)) for name, value in sorted(values.items()))
