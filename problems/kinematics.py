"""Stacked error vector and Jacobian of a problem's targets, one Pinocchio pass per update.

This is the single definition of the error (Eq. 2, 4, A7), of the Jacobian (Eq. 3, 5, A8)
and of the spring energy (Eq. 20) used by every method and by the common evaluator, so
that all stopping decisions are made on the same quantities.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from problems.problem import Problem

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
        self._weighted_sq = np.zeros(self.n_rows)
        self._plan = [
            (fid, s, t.position, t.rotation)
            for fid, s, t in zip(self.frame_ids, self.row_start, problem.targets, strict=True)
        ]
        self.frame_rotations = [np.eye(3) for _ in problem.targets]

    def update(self, q: np.ndarray) -> None:
        """Recompute e and J at ``q`` (forward kinematics + joint Jacobians, once)."""
        model, data, e, J = self.model, self.data, self.e, self.J
        pin.computeJointJacobians(model, data, q)
        for i, (fid, s, position, rotation) in enumerate(self._plan):
            placement = pin.updateFramePlacement(model, data, fid)
            e[s : s + 3] = position - placement.translation
            jac = pin.getFrameJacobian(model, data, fid, _LWA)
            if rotation is None:
                J[s : s + 3] = jac[:3]
            else:
                frame_rotation = placement.rotation
                self.frame_rotations[i] = frame_rotation
                e[s + 3 : s + 6] = pin.log3(rotation @ frame_rotation.T)
                J[s : s + 6] = jac

    def level_energy(self, spring: np.ndarray | None = None) -> np.ndarray:
        """Spring energy of each level, V_l = 1/2 sum k e^2 over the level's rows (Eq. 20).

        Args:
            spring: Row springs to use; defaults to the problem's unscaled springs.
        """
        np.multiply(self.e, self.e, out=self._weighted_sq)
        self._weighted_sq *= self.spring if spring is None else spring
        return 0.5 * np.bincount(self.row_level, self._weighted_sq, minlength=self.n_levels)

    def target_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Position error norm (length unit) and orientation error angle (rad) per target."""
        position = np.empty(len(self._plan))
        orientation = np.zeros(len(self._plan))
        for i, (_, s, _, rotation) in enumerate(self._plan):
            position[i] = np.linalg.norm(self.e[s : s + 3])
            if rotation is not None:
                orientation[i] = np.linalg.norm(self.e[s + 3 : s + 6])
        return position, orientation
