"""``oink``: roboplan's OInK (``roboplan.optimal_ik``), C++ differential IK over ProxQP with
integer task priorities, one ``Oink.solveIk`` per iteration of the common driver.

**The scene.** roboplan's ``Scene`` of the robot's whole kinematic tree, generated from its
Pinocchio model in metres with a link per target frame
(:mod:`ikbench.methods.adapters.roboplan_scene`), built once per Robot object and frames.

**The QP.** OInK minimizes, over the joint step dq (rad),
``sum_t 1/2 ||W_t (J_t dq + e_t)||^2 + 1/2 mu_t ||dq||^2 + 1/2 r ||dq||^2`` subject to its
constraints, with e_t the SE(3) error of target t's frame (metres, rad), J_t its Jacobian,
``W_t = diag(position_cost I3, orientation_cost I3)`` and ``mu_t = lm_damping ||W_t e_t||^2``.
A task of ``priority`` p > 1 is projected into the null space of the tasks of priorities
< p (a damped pseudo-inverse projector, OInK's ``rebuildNullspaceProjector``).

**Levels and springs.** Level l is OInK priority ``l + 1``: strict priorities. A target's
springs become its costs, ``position_cost = sqrt(K_f) u`` and ``orientation_cost =
sqrt(K_m)``, u the robot's length units per metre (1000 for ``paper9`` in mm, 1 for the
robots in m), so that ``1/2 ||W_t e_t||^2`` is the target's spring energy of Eq. 20 in the
problem's energy unit (K_f per squared length unit, K_m per squared rad). With
``lm_damping = 1/4`` (the default), ``mu_t`` is V_t / 2, the energy term of Eq. 26's
damping. The regularization r defaults to OInK's own 1e-12; ``"problem"`` sets it to delta
(Eq. 38, energy unit), the rest of Eq. 26, but measured on the paper's Tests 1-4 that
stalls OInK (247 iterations on Test 1's top level alone, none of the four converged in
1000 with both levels), while 1e-12 converges on all four in 7-18. A position-only target has
``orientation_cost = 0`` and, before every step, the frame's current rotation as its target
rotation, so that its error is the position error alone (as for ``mink``).

**The loop.** :func:`ikbench.methods.iterate`: one Pinocchio pass per iterate and the
common stopping rule, then ``dq`` from ``solveIk(q, tasks, limits, dq)``. OInK has no loop
of its own. Everything (scene, solver, tasks, limits, the dq buffer) is built once per
problem structure in :meth:`Oink.prepare_structure`; a query sets the target transforms
(and rebuilds the tasks only if its springs differ from the last query's).

**Joint limits**: OInK's ``PositionLimit`` (gain ``limit_gain``) inside the QP when the
robot has limits, and the driver's clamp after the update (as for ``mink`` and ``hqp``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ikbench.methods.adapters.roboplan_scene import RoboplanScene, roboplan_scene, transform_m
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.interface import (
    EVERY_SUITE,
    FigureStyle,
    Method,
    MethodInfo,
    Parameter,
)
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.problems import Problem, Result, TaskStack

OINK_CAPABILITIES = Capabilities(
    priorities="strict",
    position_only=True,
    manifold=True,  # continuous joints: roboplan's q is Pinocchio's (cos, sin) pairs too
    floating_base=False,
    joint_limits="constraint",
)


def task_costs(problem: Problem, metres_per_unit: float) -> list[tuple[float, float]]:
    """(position_cost, orientation_cost) of each target: sqrt(K_f) / metres_per_unit and
    sqrt(K_m) (0 for a position-only target), see the module docstring."""
    return [
        (
            float(np.sqrt(t.kf)) / metres_per_unit,
            float(np.sqrt(t.km)) if t.rotation is not None else 0.0,
        )
        for t in problem.targets
    ]


class OinkSolver:
    """OInK prepared for one problem structure (module docstring).

    Attributes:
        split: :data:`~ikbench.methods.framework.prepared.PREPARED`.
    """

    split = PREPARED

    def __init__(self, problem: Problem, params: dict[str, Any]) -> None:
        self.structure = problem.structure
        from roboplan.optimal_ik import Oink, OinkSettings, PositionLimit

        self.params = params
        self.robot = problem.robot
        self.rp: RoboplanScene = roboplan_scene(problem.robot, [t.frame for t in problem.targets])
        settings = OinkSettings()
        settings.eps_abs = float(params["eps_abs"])
        settings.warm_start = bool(params["warm_start"])
        self.oink = Oink(self.rp.scene, settings)
        self.limits: list[Any] = []
        if problem.robot.has_limits:
            self.limits = [PositionLimit(self.oink, float(params["limit_gain"]))]
        self.dq = np.zeros(self.oink.num_variables)
        self.stack = TaskStack(problem)
        self.position_only = [i for i, t in enumerate(problem.targets) if t.rotation is None]
        self._costs: list[tuple[float, float]] = []
        self.tasks: list[Any] = []
        self._build_tasks(problem)

    def _build_tasks(self, problem: Problem) -> None:
        """One FrameTask per target at priority level + 1, costs from the springs."""
        from roboplan.core import CartesianConfiguration
        from roboplan.optimal_ik import FrameTask, FrameTaskOptions

        self._costs = task_costs(problem, self.rp.metres_per_unit)
        self.tasks = []
        for target, (position_cost, orientation_cost) in zip(
            problem.targets, self._costs, strict=True
        ):
            options = FrameTaskOptions(
                position_cost=position_cost,
                orientation_cost=orientation_cost,
                task_gain=1.0,
                lm_damping=float(self.params["lm_damping"]),
                priority=target.level + 1,
            )
            goal = CartesianConfiguration("", target.frame, np.eye(4))
            self.tasks.append(FrameTask(self.oink, self.rp.scene, goal, options))

    def _set_query(self, problem: Problem) -> None:
        if task_costs(problem, self.rp.metres_per_unit) != self._costs:
            self._build_tasks(problem)
        metres = self.rp.metres_per_unit
        for task, target in zip(self.tasks, problem.targets, strict=True):
            task.setTargetFrameTransform(transform_m(target.position, target.rotation, metres))

    def solve(self, problem: Problem) -> Result:
        check_structure(problem, self.structure)
        self._set_query(problem)
        self.stack.set_query(problem)
        regularization = self.params["regularization"]
        r = float(problem.damping if regularization == "problem" else regularization)
        oink, tasks, limits, dq = self.oink, self.tasks, self.limits, self.dq
        metres = self.rp.metres_per_unit
        goal = np.eye(4)
        position_only = [
            (i, tasks[i], problem.targets[i].position * metres) for i in self.position_only
        ]

        def step(q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int) -> np.ndarray:
            for i, task, position_m in position_only:
                goal[:3, :3] = stack.frame_rotations[i]
                goal[:3, 3] = position_m
                task.setTargetFrameTransform(goal)
            oink.solveIk(q, tasks, limits, dq, r)
            return dq

        return iterate(problem, step, stack=self.stack, info={"regularization": r})


class OinkMethod(Method):
    """roboplan's OInK: one ProxQP per iteration, levels as OInK priorities."""

    name = "oink"
    description = "roboplan OInK (C++ QP differential IK over ProxQP), levels as priorities"
    info = MethodInfo(
        role="peer",
        rank=120,
        suites=(EVERY_SUITE,),
        style=FigureStyle("#882255", "P", ":"),
        qp="native",
    )
    capabilities = OINK_CAPABILITIES
    # ProxQP is compiled into roboplan-oink (its build requires libproxsuite 0.7.3, header
    # only), not the proxsuite Python package: the version is roboplan-oink's
    distributions = ("roboplan-oink", "roboplan-core")
    parameters = {
        "lm_damping": Parameter(
            0.25,
            "OInK's LM damping per task, unitless; 1/4 gives the V/2 term of Eq. 26",
            minimum=0.0,
        ),
        "regularization": Parameter(
            1e-12,
            "OInK's Tikhonov term r of the QP Hessian, energy/rad^2; 'problem' = delta (Eq. 38)",
            minimum=0.0,
            sentinels=("problem",),
        ),
        "limit_gain": Parameter(
            0.95,
            "OInK PositionLimit gain in (0, 1]",
            minimum=0.0,
            maximum=1.0,
            exclusive_minimum=True,
        ),
        "eps_abs": Parameter(
            1e-6,
            "ProxQP's absolute tolerance on the residuals (OInK's default)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "warm_start": Parameter(
            False, "ProxQP warm start from the previous QP (across queries too: no reset)"
        ),
    }

    def prepare_structure(self, problem: Problem) -> OinkSolver:
        """The scene, solver, tasks and limits for the structure of ``problem``."""
        return OinkSolver(problem, dict(self.params))

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)
