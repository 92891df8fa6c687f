"""Stacked error vector and Jacobian of a problem's targets, one Pinocchio pass per update.

This is the single definition of the error (Eq. 2, 4, A7), of the Jacobian (Eq. 3, 5, A8)
and of the spring energy (Eq. 20) used by every method and by the common evaluator, so
that all stopping decisions are made on the same quantities.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ikbench.problems.problem import Problem
from ikbench.problems.target import Target

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TaskStack:
    """Preallocated e(q), J(q) and per-row springs for all targets of a problem.

    Rows are ordered target by target; a full-pose target has 6 rows (position, then the
    angle-axis orientation error), a position-only target 3. Positions are in the robot's
    length unit, orientations in rad; J maps joint velocities to the world-frame linear
    velocity of the frame origin and the world-frame angular velocity (Pinocchio's
    ``LOCAL_WORLD_ALIGNED``), as in Eq. 3.

    Attributes:
        e: Error vector e(q), shape (m,).
        J: Jacobian, shape (m, n).
        spring: Diagonal of K (Eq. 12 / A9), shape (m,).
        row_level: Priority level of each row, shape (m,).
        target_level: Priority level of each target.
    """

    def __init__(self, problem: Problem) -> None:
        robot = problem.robot
        self.model = robot.model
        self.data = self.model.createData()
        self.n_levels = problem.n_levels
        self.targets = problem.targets
        self.frame_ids = [robot.frame_id(t.frame) for t in problem.targets]
        self.row_start: list[int] = []
        springs: list[float] = []
        levels: list[int] = []
        start = 0
        for t in problem.targets:
            self.row_start.append(start)
            springs += [t.kf] * 3 + ([t.km] * 3 if t.has_orientation else [])
            levels += [t.level] * t.n_rows
            start += t.n_rows
        self.n_rows = start
        self.spring = np.array(springs)
        self.row_level = np.array(levels, dtype=np.intp)
        self.target_level = np.array([t.level for t in problem.targets], dtype=np.intp)
        self.e = np.zeros(self.n_rows)
        self.J = np.zeros((self.n_rows, self.model.nv))
        self._squared = np.zeros(self.n_rows)
        # 1/2 K per row and level, so that level energies are one matrix-vector product.
        self._half_spring_by_level = np.zeros((self.n_rows, self.n_levels))
        self._half_spring_by_level[np.arange(self.n_rows), self.row_level] = 0.5 * self.spring
        # 0/1 matrices summing the squared error rows of each target: position and rotation.
        self._position_rows = np.zeros((self.n_rows, len(problem.targets)))
        self._rotation_rows = np.zeros((self.n_rows, len(problem.targets)))
        for i, (s, t) in enumerate(zip(self.row_start, problem.targets, strict=True)):
            self._position_rows[s : s + 3, i] = 1.0
            self._rotation_rows[s + 3 : s + t.n_rows, i] = 1.0
        self.stopping = problem.stopping
        self._rule_targets = np.isin(self.target_level, problem.stopping.levels)
        self._plan = []
        for i, (fid, s, t) in enumerate(
            zip(self.frame_ids, self.row_start, problem.targets, strict=True)
        ):
            rows = t.n_rows
            rotation_rows = self.e[s + 3 : s + 6] if t.has_orientation else None
            self._plan.append(
                (
                    i,
                    fid,
                    self.e[s : s + 3],
                    rotation_rows,
                    self.J[s : s + rows],
                    rows,
                    t.position,
                    t.rotation,
                )
            )
        self.frame_rotations = [np.eye(3) for _ in problem.targets]

    def update(self, q: np.ndarray) -> None:
        """Recompute e and J at ``q`` (forward kinematics + joint Jacobians, once)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        for i, fid, e_position, e_rotation, jacobian, rows, position, rotation in self._plan:
            placement = pin.updateFramePlacement(model, data, fid)
            np.subtract(position, placement.translation, out=e_position)
            frame_jacobian = pin.getFrameJacobian(model, data, fid, _LWA)
            if e_rotation is None:
                jacobian[...] = frame_jacobian[:rows]
            else:
                jacobian[...] = frame_jacobian
                frame_rotation = placement.rotation
                self.frame_rotations[i] = frame_rotation
                e_rotation[...] = pin.log3(np.dot(rotation, frame_rotation.T))

    def level_energy(self) -> np.ndarray:
        """Spring energy of each level, V_l = 1/2 sum K e^2 over the level's rows (Eq. 20).

        Unscaled springs. A method that scales level l's springs by s_l has energy
        ``sum_l s_l V_l`` (the scaling is per level, so it factors out).
        """
        np.multiply(self.e, self.e, out=self._squared)
        return np.dot(self._squared, self._half_spring_by_level)

    def rows(self) -> list[tuple[int, Target]]:
        """(first row, target) of every target."""
        return list(zip(self.row_start, self.targets, strict=True))

    def target_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Position error norm (length unit) and orientation error angle (rad) per target."""
        np.multiply(self.e, self.e, out=self._squared)
        position = np.sqrt(np.dot(self._squared, self._position_rows))
        return position, np.sqrt(np.dot(self._squared, self._rotation_rows))

    def stopping_met(self, level_energy: np.ndarray) -> bool:
        """Whether the problem's stopping rule holds at the last update (level energies given)."""
        rule = self.stopping
        if not rule.needs_target_errors:
            return rule.is_met(level_energy)
        position, orientation = self.target_errors()
        targets = self._rule_targets
        return rule.is_met(level_energy, position[targets], orientation[targets])
