"""``mink``: QP-based differential IK with the mink library (module named ``mink_qp`` so that
it is never confused with the ``mink`` package it uses).

Each iteration of :func:`ikbench.methods.iterate` (whose Pinocchio pass makes the common
stopping decision) updates a ``mink.Configuration`` at the same q_k and returns
``mink.solve_ik(configuration, tasks, dt=1, ...)`` as the step. The MuJoCo model is built
from the robot's Pinocchio model (:mod:`ikbench.methods.adapters.mujoco_model`, cached per robot).

Tasks: one ``mink.FrameTask`` per target, on the site of the target's frame. mink's QP is::

    min_dq  1/2 sum_t ||W_t (J_t dq + e_t)||^2 + 1/2 mu ||dq||^2,
    mu = damping + lm_damping * sum_t ||W_t e_t||^2

with e_t mink's body-frame SE(3) error and ``W_t = diag(position_cost, orientation_cost)``.
We set ``position_cost = sqrt(w_l K_f)`` and ``orientation_cost = sqrt(w_l K_m)``, so that
``W^T W`` is the target's spring matrix K (Eq. 6-7) times a level weight
``w_l = level_weight_ratio^-l`` (``priority="weights"``: the top level keeps its springs,
each lower level is 1/ratio as stiff). With ``lm_damping = 1/4``, mink's LM term is
``V_w / 2`` (V_w the weighted energy, since ``||W e||^2 = 2 V_w``), and with the default
``damping = "problem"`` the global damping is ``delta * w_min``, delta the problem's damping
constant (Eq. 38, energy unit) and ``w_min = ratio^-(levels-1)`` the lowest level weight:
so ``mu = V_w/2 + delta w_min`` is the damping of Eq. 26, and a one-level problem gets
Table 1's step up to mink's error definition. The scaling by w_min keeps delta as small
relative to the weakest springs as Eq. 26 intends: measured, an unscaled delta leaves the
lower level of reachable two-level problems unconverged after 300 iterations. delta
scales with L^2 K_f, so the defaults suit robots in mm and in m; a number given for
``damping`` is used as is (energy unit).
``priority="constraint"`` instead passes the top-level tasks as mink ``constraints=``
(hard equalities ``J dq = -e``) and only the lower levels as tasks.

A position-only target gets ``orientation_cost = 0`` and, at every iteration, the frame's
current rotation as its target rotation, so that the translational part of mink's SE(3)
error is exactly the position error (rotated into the frame), with no rotation coupling.

A free-flyer root is MuJoCo's free joint; mink's step (a MuJoCo ``qvel``, whose linear
part is in the world frame) is applied as the Pinocchio step that reaches the same
configuration as MuJoCo's own integration (``MujocoRobot.step_to_pinocchio``).

Joint limits: ``mink.ConfigurationLimit`` (gain ``limit_gain``) when the robot has limits;
none otherwise (e.g. ``paper9``). QP solver: ``solver`` through qpsolvers.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mink
import numpy as np

from ikbench.methods.adapters.mujoco_model import mujoco_robot
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.interface import (
    EVERY_SUITE,
    FigureStyle,
    Method,
    MethodInfo,
    MethodParameterError,
)
from ikbench.methods.numerics.weighted_levels import (
    qp_distributions,
    qp_parameters,
    split_tasks,
)
from ikbench.problems import Problem, Result, TaskStack

MINK_SOLVERS = ("daqp", "osqp", "proxqp", "quadprog")


def frame_tasks(problem: Problem, ratio: float, lm_damping: float) -> list[mink.FrameTask]:
    """One FrameTask per target, costs sqrt(w_l K) (see the module docstring)."""
    tasks = []
    for target in problem.targets:
        weight = ratio ** (-target.level)
        task = mink.FrameTask(
            frame_name=target.frame,
            frame_type="site",
            position_cost=np.sqrt(weight * target.kf),
            orientation_cost=np.sqrt(weight * target.km) if target.has_orientation else 0.0,
            lm_damping=lm_damping,
        )
        if target.rotation is not None:
            rotation = mink.SO3.from_matrix(target.rotation)
            task.set_target(mink.SE3.from_rotation_and_translation(rotation, target.position))
        tasks.append(task)
    return tasks


def global_damping(value: Any, problem: Problem, ratio: float) -> float:
    """mink's ``damping``: a number as is, or ``"problem"``: delta x ratio^-(levels-1)."""
    if value in (None, "problem"):
        return float(problem.damping) * ratio ** (-(problem.n_levels - 1))
    return float(value)


class MinkQp(Method):
    """mink FrameTasks, priority by level weights or top level as constraints."""

    name = "mink"
    description = "mink QP differential IK on a MuJoCo copy of the robot"
    info = MethodInfo(
        role="baseline",
        rank=50,
        suites=(EVERY_SUITE,),
        style=FigureStyle("#E69F00", "D", "-."),
    )
    capabilities = Capabilities(priorities="weighted", joint_limits="constraint")
    parameters = qp_parameters("mink", MINK_SOLVERS, "global")
    distributions = ("mink", "mujoco")

    @classmethod
    def distributions_for(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        """mink, MuJoCo, qpsolvers and the selected QP solver's distribution."""
        return (*cls.distributions, *qp_distributions(params["solver"]))

    def _checked(self, problem: Problem) -> dict[str, float]:
        """Numeric parameters as floats (ranges are checked when the variant is made)."""
        values = {
            k: float(self.params[k]) for k in ("level_weight_ratio", "lm_damping", "limit_gain")
        }
        damping = global_damping(self.params["damping"], problem, values["level_weight_ratio"])
        if not (np.isfinite(damping) and damping >= 0):
            raise MethodParameterError(
                f"method {self.name!r}: damping={self.params['damping']!r} is out of range"
            )
        values["damping"] = damping
        return values

    def prepare(self, problem: Problem) -> None:
        """The MuJoCo model of the robot (built once per Robot object), before the timer."""
        mujoco_robot(problem.robot)

    def solve(self, problem: Problem) -> Result:
        values = self._checked(problem)
        mj = mujoco_robot(problem.robot)
        configuration = mink.Configuration(mj.model, mj.to_mujoco(problem.q0))
        tasks = frame_tasks(problem, values["level_weight_ratio"], values["lm_damping"])
        position_only, constraints, objective = split_tasks(
            tasks, problem, hard_top_level=self.params["priority"] == "constraint"
        )
        limits: list[Any] = []
        if problem.robot.has_limits:
            limits = [mink.ConfigurationLimit(mj.model, gain=values["limit_gain"])]
        solver, damping = self.params["solver"], values["damping"]

        def step(q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            configuration.update(mj.to_mujoco(q))
            for task, target in position_only:
                frame = configuration.get_transform_frame_to_world(target.frame, "site")
                rotation = frame.rotation()
                task.set_target(mink.SE3.from_rotation_and_translation(rotation, target.position))
            velocity = mink.solve_ik(
                configuration,
                objective,
                dt=1.0,
                solver=solver,
                damping=damping,
                limits=limits,
                constraints=constraints or None,
            )
            return mj.step_to_pinocchio(q, velocity)

        return iterate(problem, step, info={"damping": damping})
