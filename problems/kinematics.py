"""Stacked error vector and Jacobian of a problem's targets, one Pinocchio pass per update.

This is the single definition of the error (Eq. 2, 4, A7), of the Jacobian (Eq. 3, 5, A8),
of the spring energy (Eq. 20) and of the stopping test used by every method and by the
common evaluator, so that all stopping decisions are made on the same quantities.

One update is Pinocchio's own pass, ``computeJointJacobians`` (forward kinematics and the
world-frame joint Jacobians), and then one compiled call, :func:`update_stack`, that reads
Pinocchio's arrays in place and assembles every target: its frame placement
(``oMi[joint] * placement``, as ``updateFramePlacement``), its ``LOCAL_WORLD_ALIGNED``
Jacobian (as ``getFrameJacobian``: the supporting joints' columns, the linear part moved to
the frame origin, ``v - p x w``), the position error and the orientation error
``log3(R_d R^T)``. The compiled methods call the same kernels inside their own iteration.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ikbench.problems.compiled import (
    Packed,
    fseg,
    inline,
    iseg,
    jit,
    log3,
    matmul3_transposed,
    memory,
    pinocchio_views,
)
from ikbench.problems.problem import Problem
from ikbench.problems.robot import Robot
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.target import Target

# Slots of a stack's packed buffers (see ikbench.problems.compiled.Packed).
E, J, SPRING, PLACEMENT, DESIRED, FRAME_ROTATION = 0, 1, 2, 3, 4, 5
LEVEL_ENERGY, POSITION_ERROR, ORIENTATION_ERROR, TOLERANCE, WORK = 6, 7, 8, 9, 10
DIMS, PINOCCHIO, TARGET, COLUMNS, ROW_LEVEL, RULE_LEVEL = 11, 12, 13, 14, 15, 16
AXIS_ERROR = 17  # per target the largest |position error| component, then |orientation| one
N_SLOTS = 18
# DIMS: rows m, joints nv, targets, levels, Pinocchio joints; TARGET: per target its first
# row, rows (3 or 6), parent joint and whether the stopping rule applies to it.
TARGET_FIELDS = 4


class TaskStack:
    """Preallocated e(q), J(q) and per-row springs for all targets of a problem.

    Rows are ordered target by target; a full-pose target has 6 rows (position, then the
    angle-axis orientation error), a position-only target 3. Positions are in the robot's
    length unit, orientations in rad; J maps joint velocities to the world-frame linear
    velocity of the frame origin and the world-frame angular velocity (Pinocchio's
    ``LOCAL_WORLD_ALIGNED``), as in Eq. 3.

    The arrays live in two packed buffers, ``floats`` and ``ints`` (the kernels' arguments);
    the attributes below are views into them.

    Attributes:
        e: Error vector e(q), shape (m,).
        J: Jacobian, shape (m, n).
        spring: Diagonal of K (Eq. 12 / A9), shape (m,).
        row_level: Priority level of each row, shape (m,).
        target_level: Priority level of each target.
        frame_rotations: World rotation of each target frame at the last update, (T, 3, 3).
    """

    def __init__(self, problem: Problem) -> None:
        robot = problem.robot
        self.model = robot.model
        self.data = self.model.createData()
        self.n_levels = problem.n_levels
        self.targets = problem.targets
        self.stopping = problem.stopping
        self.frame_ids = [robot.frame_id(t.frame) for t in problem.targets]
        self.row_start = list(np.cumsum([0] + [t.n_rows for t in problem.targets])[:-1])
        self.n_rows = sum(t.n_rows for t in problem.targets)
        self.target_level = np.array([t.level for t in problem.targets], dtype=np.intp)
        template, joints = _template(problem, self.frame_ids, self.row_start, self.n_rows)
        self.packed = template.copy()
        self.floats, self.ints = self.packed.floats, self.packed.ints
        self.packed.view(PINOCCHIO)[:] = pinocchio_views(self.data, joints)
        self.e = self.packed.view(E)
        self.J = self.packed.view(J)
        self.spring = self.packed.view(SPRING)
        self.row_level = self.packed.view(ROW_LEVEL)
        self.frame_rotations = self.packed.view(FRAME_ROTATION)
        self._energy = self.packed.view(LEVEL_ENERGY)
        self._query_views()

    def _query_views(self) -> None:
        """Per-target views of the query's segments (desired pose, springs), made once so
        that writing a query creates no array."""
        desired, spring = self.packed.view(DESIRED), self.spring
        self._desired_rotation = [desired[i, :9].reshape(3, 3) for i in range(len(self.targets))]
        self._desired_position = [desired[i, 9:] for i in range(len(self.targets))]
        rows = zip(self.row_start, (t.n_rows for t in self.targets), strict=True)
        self._spring_rows = [(spring[r : r + 3], spring[r + 3 : r + n]) for r, n in rows]
        self._tolerance = self.packed.view(TOLERANCE)
        self._judged = tuple(
            self.packed.view(slot)
            for slot in (LEVEL_ENERGY, POSITION_ERROR, ORIENTATION_ERROR, AXIS_ERROR)
        )
        self._query_index = self._query_positions()

    def _query_positions(self) -> np.ndarray:
        """Where :func:`query_values` go in ``floats``, in its order, read off the query's
        views (:meth:`_query_views`, the one place that knows the layout): per target its
        desired rotation (if it has one) and position, then every target's spring rows,
        then the three tolerance values. While they are read, ``floats`` holds each
        entry's own index."""
        floats = self.floats
        saved = floats.copy()
        floats[:] = np.arange(floats.size)
        index: list[float] = []
        for i, t in enumerate(self.targets):
            if t.rotation is not None:
                index += self._desired_rotation[i].ravel().tolist()
            index += self._desired_position[i].tolist()
        for forces, torques in self._spring_rows:  # no torque rows for a position-only target
            index += forces.tolist() + torques.tolist()
        index += self._tolerance.tolist()
        floats[:] = saved
        return np.array(index, dtype=np.intp)

    def set_query(self, problem: Problem) -> None:
        """Make the stack that of ``problem``, a problem of the same structure (same robot,
        target frames, levels and orientation flags, same kind of stopping rule): its desired
        poses, springs and tolerance values, in one indexed write of the problem's
        :func:`query_values` (made once per problem object)."""
        self.targets, self.stopping = problem.targets, problem.stopping
        self.floats[self._query_index] = query_values(problem)

    def set_targets(
        self,
        positions: Sequence[np.ndarray],
        rotations: Sequence[np.ndarray | None],
        kf: Sequence[float],
        km: Sequence[float],
    ) -> None:
        """Write desired poses and springs, one entry per target in order (positions in the
        length unit, rotations 3 x 3 or None for a position-only target, K_f per squared
        length unit, K_m per squared rad); the caller checks shapes."""
        for i, position in enumerate(positions):
            self._desired_position[i][:] = position
            forces, torques = self._spring_rows[i]
            forces[:] = kf[i]
            rotation = rotations[i]
            if rotation is not None:
                self._desired_rotation[i][:] = rotation
                torques[:] = km[i]

    def set_tolerances(
        self,
        energy_tol: float | None,
        position_tol: float | None,
        orientation_tol_rad: float | None,
    ) -> None:
        """The stopping rule's tolerance values (energy unit, length unit, rad; None = unset).
        Which ones are set is part of the structure: keep the same ones set."""
        tolerance = self._tolerance
        tolerance[0] = math.nan if energy_tol is None else energy_tol
        tolerance[1] = math.nan if position_tol is None else position_tol
        tolerance[2] = math.nan if orientation_tol_rad is None else orientation_tol_rad

    def update(self, q: np.ndarray) -> None:
        """Recompute e and J at ``q`` (forward kinematics + joint Jacobians, once)."""
        pin.computeJointJacobians(self.model, self.data, q)
        update_stack(self.floats, self.ints)

    def level_energy(self) -> np.ndarray:
        """Spring energy of each level, V_l = 1/2 sum K e^2 over the level's rows (Eq. 20).

        Unscaled springs. A method that scales level l's springs by s_l has energy
        ``sum_l s_l V_l`` (the scaling is per level, so it factors out).
        """
        level_energies(self.floats, self.ints)
        return self._energy.copy()

    def rows(self) -> list[tuple[int, Target]]:
        """(first row, target) of every target."""
        return list(zip(self.row_start, self.targets, strict=True))

    def target_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Position error norm (length unit) and orientation error angle (rad) per target."""
        target_errors(self.floats, self.ints)
        return self.packed.view(POSITION_ERROR).copy(), self.packed.view(ORIENTATION_ERROR).copy()

    def stopping_met(self, level_energy: np.ndarray) -> bool:
        """Whether the problem's stopping rule holds at the last update (level energies given)."""
        self._energy[...] = level_energy
        return bool(stopping_met(self.floats, self.ints))

    def judge(self, q: np.ndarray) -> bool:
        """Everything the common evaluator reads, at ``q``, in one Pinocchio pass and one
        compiled call (:func:`judge_stack`): what :meth:`update`, :meth:`level_energy`,
        :meth:`target_errors` and :meth:`stopping_met` give, the same values, and the
        largest error component per target (:meth:`judged`). Whether the stopping rule
        holds."""
        pin.computeJointJacobians(self.model, self.data, q)
        return bool(judge_stack(self.floats, self.ints))

    def judged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Copies of what :meth:`judge` computed: the level energies, the position error
        norm (length unit) and orientation angle (rad) per target, and per target the
        largest |component| of its position error (length unit), then of its angle-axis
        orientation error (rad; 0 for a position-only target), shape (2 T,)."""
        energy, position, orientation, axes = self._judged
        return energy.copy(), position.copy(), orientation.copy(), axes.copy()


QUERIES_KEPT = 4096  # problems' query values kept per process (all forgotten beyond)
_QUERIES: dict[int, tuple[tuple[Target, ...], StoppingRule, np.ndarray]] = {}


def query_values(problem: Problem) -> np.ndarray:
    """The values a stack of ``problem``'s structure takes for its query (the order of
    :meth:`TaskStack._query_positions`): per target its desired rotation (row by row, if
    it has one) and position (length unit), then K_f on each target's 3 position rows and
    K_m on its 3 orientation rows, then the stopping rule's energy, position and orientation
    (rad) tolerances (NaN: unset). Made once per targets and stopping rule: the problems of
    one job's starts share them, as do the jobs of every method on one problem."""
    targets, rule = problem.targets, problem.stopping
    kept = _QUERIES.get(id(targets))
    if kept is not None and kept[0] is targets and kept[1] is rule:
        return kept[2]
    if len(_QUERIES) >= QUERIES_KEPT:
        _QUERIES.clear()
    values = _query_values(problem)
    _QUERIES[id(targets)] = (targets, rule, values)  # holding targets keeps its id theirs
    return values


def _query_values(problem: Problem) -> np.ndarray:
    values: list[float] = []
    for t in problem.targets:
        if t.rotation is not None:
            values += t.rotation.ravel().tolist()
        values += t.position.tolist()
    for t in problem.targets:
        values += [t.kf] * 3 + ([t.km] * 3 if t.rotation is not None else [])
    rule = problem.stopping
    tolerances = (rule.energy_tol, rule.position_tol, rule.orientation_tol_rad)
    values += [math.nan if value is None else value for value in tolerances]
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


_TEMPLATES: dict[int, tuple[Packed, list[int]]] = {}


def _template(
    problem: Problem, frame_ids: list[int], row_start: list[int], n_rows: int
) -> tuple[Packed, list[int]]:
    """The packed buffers of a problem's stack without Pinocchio's addresses, and the joints
    the targets hang on; built once per problem object (kept while it lives)."""
    key = id(problem)
    if key not in _TEMPLATES:
        _TEMPLATES[key] = _build_template(problem, frame_ids, row_start, n_rows)
        weakref.finalize(problem, _TEMPLATES.pop, key, None)
    return _TEMPLATES[key]


def _build_template(
    problem: Problem, frame_ids: list[int], row_start: list[int], n_rows: int
) -> tuple[Packed, list[int]]:
    targets, nv = problem.targets, problem.robot.model.nv
    springs = [k for t in targets for k in [t.kf] * 3 + [t.km] * (t.n_rows - 3)]
    rule = problem.stopping
    frames = [_frame_geometry(problem.robot, fid) for fid in frame_ids]
    desired, rows = [], []
    for i, (t, (joint, _, _)) in enumerate(zip(targets, frames, strict=True)):
        rotation = np.eye(3) if t.rotation is None else t.rotation
        desired.append([*np.reshape(rotation, -1), *t.position])
        rows.append([row_start[i], t.n_rows, joint, t.level in rule.levels])
    tolerances = [rule.energy_tol, rule.position_tol, rule.orientation_tol_rad]
    n_targets, n_levels = len(targets), problem.n_levels
    joints = sorted({joint for joint, _, _ in frames})
    segments = [
        (E, np.zeros(n_rows)),
        (J, np.zeros((n_rows, nv))),
        (SPRING, np.array(springs, dtype=float)),
        (PLACEMENT, np.array([f[1] for f in frames]).reshape(n_targets, 12)),
        (DESIRED, np.array(desired, dtype=float).reshape(n_targets, 12)),
        (FRAME_ROTATION, np.tile(np.eye(3), (n_targets, 1, 1))),
        (LEVEL_ENERGY, np.zeros(n_levels)),
        (POSITION_ERROR, np.zeros(n_targets)),
        (ORIENTATION_ERROR, np.zeros(n_targets)),
        (TOLERANCE, np.array([math.nan if v is None else v for v in tolerances])),
        (WORK, np.zeros(24)),
        (DIMS, np.array([n_rows, nv, n_targets, n_levels, problem.robot.model.njoints])),
        (PINOCCHIO, np.zeros(2, dtype=np.int64)),
        (TARGET, np.array(rows, dtype=np.int64).reshape(n_targets, TARGET_FIELDS)),
        (COLUMNS, np.array([f[2] for f in frames], dtype=np.int64).reshape(n_targets, nv)),
        (ROW_LEVEL, np.array([t.level for t in targets for _ in range(t.n_rows)])),
        (RULE_LEVEL, np.array([level in rule.levels for level in range(n_levels)])),
        (AXIS_ERROR, np.zeros(2 * n_targets)),
    ]
    return Packed(N_SLOTS, segments), joints


_GEOMETRY: weakref.WeakKeyDictionary[Robot, dict[int, tuple]] = weakref.WeakKeyDictionary()


def _frame_geometry(robot: Robot, frame_id: int) -> tuple[int, list[float], np.ndarray]:
    """A frame's parent joint, its placement in that joint (rotation row-major, then the
    translation) and the 0/1 mask of the velocity columns that move it (its supporting
    joints); cached per robot."""
    cache = _GEOMETRY.setdefault(robot, {})
    if frame_id not in cache:
        model = robot.model
        frame = model.frames[frame_id]
        columns = np.zeros(model.nv, dtype=np.int64)
        for joint in model.supports[frame.parentJoint][1:]:
            start = model.joints[joint].idx_v
            columns[start : start + model.joints[joint].nv] = 1
        placement = frame.placement
        local = [*placement.rotation.reshape(-1), *placement.translation]
        cache[frame_id] = (int(frame.parentJoint), local, columns)
    return cache[frame_id]


@jit
def update_stack(floats, ints):
    """e and J of every target from Pinocchio's ``data.oMi`` and ``data.J`` (Eq. 2-5, A7-A8).

    Reads the arrays Pinocchio filled in its last ``computeJointJacobians``; writes the
    segments E, J and FRAME_ROTATION of the stack's buffers.
    """
    dims, pins = iseg(ints, DIMS), iseg(ints, PINOCCHIO)
    nv, n_targets = dims[1], dims[2]
    joint_jacobians = memory(pins[0], 6 * nv)  # column-major 6 x nv, world frame
    joint_placements = memory(pins[1], 12 * dims[4])  # per joint: R column-major, then t
    e, jacobian = fseg(floats, ints, E), fseg(floats, ints, J)
    placements, desired = fseg(floats, ints, PLACEMENT), fseg(floats, ints, DESIRED)
    rotations, work = fseg(floats, ints, FRAME_ROTATION), fseg(floats, ints, WORK)
    targets, columns = iseg(ints, TARGET), iseg(ints, COLUMNS)
    position = work[12:15]
    for t in range(n_targets):
        row, rows, joint = targets[4 * t], targets[4 * t + 1], targets[4 * t + 2]
        o = joint_placements[12 * joint : 12 * joint + 12]
        local = placements[12 * t : 12 * t + 12]
        rotation = rotations[9 * t : 9 * t + 9]
        _frame_placement(o, local, rotation, position)
        for k in range(3):
            e[row + k] = desired[12 * t + 9 + k] - position[k]
        _frame_jacobian(
            joint_jacobians, columns[nv * t : nv * t + nv], position, rows, jacobian[row * nv :]
        )
        if rows == 6:
            error_rotation = work[15:24]
            matmul3_transposed(desired[12 * t : 12 * t + 9], rotation, error_rotation)
            log3(error_rotation, e[row + 3 : row + 6], work)


@inline
def _frame_placement(o, local, rotation, position):
    """oMf = oMi * placement: rotation (row-major) and position of a frame (world)."""
    for r in range(3):
        for c in range(3):
            rotation[3 * r + c] = (
                o[r] * local[c] + o[3 + r] * local[3 + c] + o[6 + r] * local[6 + c]
            )
        position[r] = o[9 + r] + (o[r] * local[9] + o[3 + r] * local[10] + o[6 + r] * local[11])


@inline
def _frame_jacobian(joint_jacobians, columns, p, rows, out):
    """LOCAL_WORLD_ALIGNED frame Jacobian at origin p: supporting columns, v - p x w."""
    nv = columns.size
    for c in range(nv):
        if columns[c] == 0:
            for r in range(rows):
                out[r * nv + c] = 0.0
            continue
        column = joint_jacobians[6 * c : 6 * c + 6]
        w0, w1, w2 = column[3], column[4], column[5]
        out[c] = column[0] - (p[1] * w2 - p[2] * w1)
        out[nv + c] = column[1] - (p[2] * w0 - p[0] * w2)
        out[2 * nv + c] = column[2] - (p[0] * w1 - p[1] * w0)
        if rows == 6:
            out[3 * nv + c] = w0
            out[4 * nv + c] = w1
            out[5 * nv + c] = w2


@jit
def level_energies(floats, ints):
    """V_l = 1/2 sum K e^2 over each level's rows, unscaled (Eq. 20), into LEVEL_ENERGY."""
    e, spring = fseg(floats, ints, E), fseg(floats, ints, SPRING)
    energy, level = fseg(floats, ints, LEVEL_ENERGY), iseg(ints, ROW_LEVEL)
    energy[:] = 0.0
    for r in range(e.size):
        energy[level[r]] += e[r] * e[r] * (0.5 * spring[r])


@jit
def target_errors(floats, ints):
    """Position error norm (length unit) and orientation angle (rad) of every target."""
    e, targets = fseg(floats, ints, E), iseg(ints, TARGET)
    position = fseg(floats, ints, POSITION_ERROR)
    orientation = fseg(floats, ints, ORIENTATION_ERROR)
    for t in range(position.size):
        row, rows = targets[4 * t], targets[4 * t + 1]
        position[t] = np.sqrt(e[row] * e[row] + e[row + 1] * e[row + 1] + e[row + 2] * e[row + 2])
        squared = 0.0
        for r in range(row + 3, row + rows):
            squared += e[r] * e[r]
        orientation[t] = np.sqrt(squared)


@jit
def stopping_met(floats, ints):
    """:meth:`StoppingRule.is_met` on LEVEL_ENERGY and the target errors: every set criterion
    on the rule's levels, energies strictly below the tolerance, errors at most it."""
    energy_tol, position_tol, orientation_tol = fseg(floats, ints, TOLERANCE)[:3]
    energy, rule_level = fseg(floats, ints, LEVEL_ENERGY), iseg(ints, RULE_LEVEL)
    if not np.isnan(energy_tol):
        for level in range(energy.size):
            if rule_level[level] and not energy[level] < energy_tol:
                return False
    if np.isnan(position_tol) and np.isnan(orientation_tol):
        return True
    target_errors(floats, ints)
    position = fseg(floats, ints, POSITION_ERROR)
    orientation = fseg(floats, ints, ORIENTATION_ERROR)
    targets = iseg(ints, TARGET)
    for t in range(position.size):
        if targets[4 * t + 3] == 0:
            continue
        if not np.isnan(position_tol) and not position[t] <= position_tol:
            return False
        if not np.isnan(orientation_tol) and not orientation[t] <= orientation_tol:
            return False
    return True


@jit
def judge_stack(floats, ints):
    """:func:`update_stack`, :func:`level_energies`, :func:`stopping_met` and
    :func:`target_errors` in one call (the common evaluator's), and into AXIS_ERROR the
    largest |component| of every target's position error, then of its orientation error (0
    for a position-only target; NaN propagates, as numpy's ``max``). Whether the stopping
    rule holds."""
    update_stack(floats, ints)
    level_energies(floats, ints)
    met = stopping_met(floats, ints)
    target_errors(floats, ints)
    e, targets, axes = fseg(floats, ints, E), iseg(ints, TARGET), fseg(floats, ints, AXIS_ERROR)
    n_targets = axes.size // 2
    for t in range(n_targets):
        row, rows = targets[4 * t], targets[4 * t + 1]
        axes[t] = _largest_magnitude(e, row, row + 3, np.abs(e[row]))
        axes[n_targets + t] = _largest_magnitude(e, row + 3, row + rows, 0.0)
    return met


@inline
def _largest_magnitude(values, start, stop, initial):
    """max(initial, |values[start:stop]|), NaN if any is NaN."""
    largest = initial
    for r in range(start, stop):
        magnitude = np.abs(values[r])
        if np.isnan(magnitude) or magnitude > largest:
            largest = magnitude
    return largest
