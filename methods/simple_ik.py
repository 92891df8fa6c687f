"""``simple_ik``: roboplan's SimpleIk (``roboplan.simple_ik``), a C++ damped pseudo-inverse
iteration ``q <- q + step_size J^T (J J^T + damping I)^-1 e`` with random restarts and a
wall-clock budget, on one pose of one frame.

**The scene.** roboplan's ``Scene`` of the robot, generated from its Pinocchio model in
metres (:mod:`ikbench.methods.adapters.roboplan_scene`), built once per Robot object and
frame; the solver object once per structure and settings (:meth:`SimpleIkMethod.
prepare_structure`).

**The query.** One full pose of one frame, metres
(:mod:`ikbench.methods.framework.single_pose`). SimpleIk's goal is a full pose, so a
position-only pose cannot be asked (``position_only=False``; a position-only target on the
frame of a full-pose target merges into it).

**The stopping rule, conservatively.** SimpleIk accepts a configuration when the norms of
its linear error (m) and angular error (rad) are within ``max_linear_error_norm`` and
``max_angular_error_norm``; with the problem's bounds P, A of
:func:`~ikbench.methods.framework.single_pose.norm_tolerances` these are ``margin P`` and
``margin A`` (margin :data:`~ikbench.methods.framework.single_pose.TOLERANCE_MARGIN`), which
imply our rule. Its claims are re-verified by the common evaluator all the same.

**Its loop.** At most ``max_iters`` updates per try (default: the problem's cap) from q0,
then ``max_restarts`` restarts from roboplan's random configurations (default 0: a single
start from q0, as every other method gets; its RNG is seeded with :data:`RNG_SEED` before
every solve so that the draws repeat), all within ``max_time_ms`` (wall clock). No
iteration count is reported (the row's ``iterations`` is 0), no trace exists; on failure
the row keeps q0.

**Joint limits**: inside its iteration (a joint whose step would cross a limit is pinned on
it and the step re-solved without it). Collision checking is off (ikbench's robots have no
collision geometry in the scene).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ikbench.methods.adapters.roboplan_scene import roboplan_scene
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.interface import EVERY_SUITE, Method, MethodInfo, Parameter
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.methods.framework.single_pose import TOLERANCE_MARGIN, norm_tolerances, single_pose
from ikbench.problems import Problem, Result, Status

OWN_LOOP_NOTE = "own compiled loop with a time budget: no iteration count, no trace"
RNG_SEED = 0  # SimpleIk's restart draws, before every solve


def simple_ik_tolerances(problem: Problem) -> tuple[float, float]:
    """SimpleIk's (linear m, angular rad) error norm bounds implying the problem's rule."""
    position, angle = norm_tolerances(problem)
    return TOLERANCE_MARGIN * position, TOLERANCE_MARGIN * angle


class SimpleIkSolver:
    """SimpleIk prepared for one structure: scene, options and solver built once; a query
    sets the tolerances and iteration cap when they change, the goal and the start."""

    split = PREPARED

    def __init__(self, problem: Problem, params: dict[str, Any]) -> None:
        self.structure = problem.structure
        from roboplan.core import CartesianConfiguration, JointConfiguration

        self.params = params
        self.frame = problem.targets[0].frame
        self.rp = roboplan_scene(problem.robot, [self.frame])
        self.goal = CartesianConfiguration("", self.frame, np.eye(4))
        self.start = JointConfiguration(list(self.rp.joint_names), np.array(problem.q0))
        self.solution = JointConfiguration()
        self._key: tuple | None = None
        self.solver: Any = None

    def _options_for(self, problem: Problem) -> None:
        """(Re)build the solver when the query's tolerances or cap differ from the last."""
        from roboplan.simple_ik import SimpleIk, SimpleIkOptions

        linear, angular = simple_ik_tolerances(problem)
        max_iters = self.params["max_iters"]
        iters = int(problem.max_iter if max_iters == "problem" else max_iters)
        key = (linear, angular, iters)
        if key == self._key:
            return
        options = SimpleIkOptions(
            max_iters=iters,
            max_time=float(self.params["max_time_ms"]) / 1000.0,
            max_restarts=int(self.params["max_restarts"]),
            step_size=float(self.params["step_size"]),
            damping=float(self.params["damping"]),
            max_linear_error_norm=linear,
            max_angular_error_norm=angular,
            check_collisions=False,
            fast_return=True,
        )
        self.solver = SimpleIk(self.rp.scene, options)
        self._key = key

    def solve(self, problem: Problem) -> Result:
        check_structure(problem, self.structure)
        pose = single_pose(problem)
        self._options_for(problem)
        self.goal.tform = pose.transform_m
        self.start.positions = np.array(problem.q0, dtype=float)
        self.solver.setRngSeed(RNG_SEED)
        found = bool(self.solver.solveIk(self.goal, self.start, self.solution))
        q = np.array(self.solution.positions if found else problem.q0, dtype=float)
        return Result(
            q=q,
            status=Status.CONVERGED if found else Status.MAX_ITER,
            iterations=0,
            message=OWN_LOOP_NOTE,
        )


class SimpleIkMethod(Method):
    """roboplan's SimpleIk: damped pseudo-inverse, restarts, time budget, one full pose."""

    name = "simple_ik"
    description = "roboplan SimpleIk (C++ damped pseudo-inverse, restarts, time budget)"
    info = MethodInfo(role="peer", rank=130, suites=(EVERY_SUITE,))
    capabilities = Capabilities.single_pose(
        position_only=False, joint_limits="constraint", continuous=True
    )
    distributions = ("roboplan-simple-ik", "roboplan-core")
    parameters = {
        "max_iters": Parameter(
            "problem", "updates per try; 'problem' = the problem's iteration cap", minimum=1
        ),
        "max_restarts": Parameter(
            0, "restarts from random configurations after the first try (0: q0 only)", minimum=0
        ),
        "max_time_ms": Parameter(
            5.0,
            "wall-clock budget per solve, ms (SimpleIk's default)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "step_size": Parameter(
            0.25,
            "step gain of the update (SimpleIk's default)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "damping": Parameter(
            1e-3, "damping of the pseudo-inverse, m^2 (SimpleIk's default)", minimum=0.0
        ),
    }

    def prepare_structure(self, problem: Problem) -> SimpleIkSolver:
        """The scene and goal buffers for the structure of ``problem``."""
        return SimpleIkSolver(problem, dict(self.params))

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)
