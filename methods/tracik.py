"""``tracik``: TRAC-IK (Beeson & Ames 2015) through ``pytracik``: KDL's Newton-Raphson with
random restarts and an SQP (NLopt) run side by side in two threads until one finds a pose
within its tolerance or the time budget is spent.

**The robot.** The chain to the target frame (:mod:`ikbench.methods.adapters.serial_chain`:
the robot's own URDF when it holds that chain, else one generated from the Pinocchio model;
visuals and collisions left out), loaded by TRAC-IK's URDF parser, with the joint limits
set from the Pinocchio model (``pytracik.set_joint_limits``): pytracik 0.0.3 reads the
Panda's as [0, 0] for six of its seven joints. Built in :meth:`TracIk.prepare` (outside the
timer), once per Robot object, frame, budget, eps and solve type; :class:`TracIkSolver`
holds it for the queries of a structure (one object per eps: TRAC-IK has no eps setter).

**The query.** One full pose of one frame, metres
(:mod:`ikbench.methods.framework.single_pose`); pytracik exposes no tolerance bounds, so a
position-only pose cannot be asked (``position_only=False``).

**The stopping rule, conservatively.** TRAC-IK accepts a pose when every component of the
twist error (position in m, rotation vector in rad) is within ``eps``, so the norms are
within sqrt(3) eps: ``eps = margin min(P, A) / sqrt(3)`` with the bounds P, A of
:func:`~ikbench.methods.framework.single_pose.norm_tolerances` implies our rule. Its
claims are re-verified by the common evaluator all the same.

**Its loop.** Internal restarts until ``timeout_ms`` (wall clock) is spent; no iteration
count is reported (the row's ``iterations`` is 0) and no trace exists. On failure it
returns nothing and the row keeps q0. ``solve_type``: ``Speed`` returns the first solution,
``Distance`` the one closest to q0 found in the budget, ``Manip1``/``Manip2`` the most
manipulable.

**Joint limits**: inside both solvers (KDL clamps, NLopt bounds), revolute joints moved by
whole turns to within one turn of q0 and into their range.
"""

from __future__ import annotations

import math
import os
import sys
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.methods.adapters.kinematic_urdf import kinematic_urdf
from ikbench.methods.adapters.serial_chain import serial_chain
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.interface import EVERY_SUITE, Method, MethodInfo, Parameter
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.methods.framework.single_pose import TOLERANCE_MARGIN, norm_tolerances, single_pose
from ikbench.problems import Problem, Result, Robot, Status

SOLVE_TYPES = ("Speed", "Distance", "Manip1", "Manip2")
OWN_LOOP_NOTE = "own compiled loop with restarts: no iteration count, no per-iteration trace"

_SOLVERS: weakref.WeakKeyDictionary[Robot, dict[tuple, Any]] = weakref.WeakKeyDictionary()


@contextmanager
def _quiet() -> Iterator[None]:
    """File descriptors 1 and 2 to /dev/null (TRAC-IK's URDF parser prints to both)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "w") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def tracik_eps(problem: Problem) -> float:
    """TRAC-IK's per-component eps that implies the problem's rule (module docstring)."""
    position, angle = norm_tolerances(problem)
    return TOLERANCE_MARGIN * min(position, angle) / math.sqrt(3.0)


def tracik_solver(robot: Robot, frame: str, timeout_s: float, eps: float, solve_type: str) -> Any:
    """A TRAC_IK object for the chain of ``robot`` to ``frame`` with Pinocchio's limits (built
    once per Robot object and arguments)."""
    import pytracik

    key = (frame, timeout_s, eps, solve_type)
    per_robot = _SOLVERS.setdefault(robot, {})
    if key not in per_robot:
        chain = serial_chain(robot, frame)
        with _quiet():
            solver = pytracik.TRAC_IK(
                chain.base_link,
                chain.tip_link,
                kinematic_urdf(chain.urdf_text),
                timeout_s,
                eps,
                getattr(pytracik.SolveType, solve_type),
            )
        if pytracik.get_num_joints(solver) != chain.n:
            raise ValueError(f"TRAC-IK found no chain of {chain.n} joints to {chain.tip_link!r}")
        big = float(np.finfo(np.float32).max)  # TRAC-IK's "unbounded"
        pytracik.set_joint_limits(
            solver,
            np.nan_to_num(chain.lower, neginf=-big).tolist(),
            np.nan_to_num(chain.upper, posinf=big).tolist(),
        )
        per_robot[key] = solver
    return per_robot[key]


class TracIk(Method):
    """TRAC-IK (pytracik): time-budgeted, internal restarts, one full pose."""

    name = "tracik"
    description = "TRAC-IK via pytracik (KDL + NLopt SQP, restarts within a time budget)"
    info = MethodInfo(
        role="peer",
        rank=110,
        suites=(EVERY_SUITE,),
        threads=2,  # KDL and NLopt race in two threads against the wall-clock budget
    )
    capabilities = Capabilities.single_pose(
        position_only=False, joint_limits="constraint", continuous=True
    )
    distributions = ("pytracik",)
    parameters = {
        "timeout_ms": Parameter(
            5.0,
            "TRAC-IK's time budget per solve, ms (wall clock)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "eps": Parameter(
            "problem",
            "bound on each twist error component, m and rad; 'problem' = implied by the rule",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "solve_type": Parameter("Speed", "which solution TRAC-IK returns", SOLVE_TYPES),
    }

    def _solver(self, problem: Problem) -> Any:
        return tracik_solver(
            problem.robot,
            problem.targets[0].frame,
            self.timeout_s(),
            self.eps(problem),
            self.params["solve_type"],
        )

    def timeout_s(self) -> float:
        """TRAC-IK's time budget, s."""
        return float(self.params["timeout_ms"]) / 1000.0

    def eps(self, problem: Problem) -> float:
        """TRAC-IK's eps for ``problem`` (m and rad): the parameter, or the rule's."""
        eps = self.params["eps"]
        return float(tracik_eps(problem) if eps == "problem" else eps)

    def prepare(self, problem: Problem) -> None:
        """The TRAC_IK object of the problem's frame (cached), before the timer."""
        self._solver(problem)

    def prepare_structure(self, problem: Problem) -> TracIkSolver:
        """TRAC-IK prepared for the structure of ``problem`` (:class:`TracIkSolver`)."""
        return TracIkSolver(self, problem)

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)


class TracIkSolver:
    """TRAC-IK prepared for one problem structure: the chain and its TRAC_IK object (chain,
    limits, budget, solve type and eps) are built once. TRAC-IK takes eps when the object is
    made and has no setter, so the objects are kept by eps: a query whose tolerances give
    another eps than those seen builds its object first (once; the harness's pose queries
    share one eps). A query passes its pose and q0.

    Attributes:
        split: :data:`~ikbench.methods.framework.prepared.PREPARED`.
    """

    split = PREPARED

    def __init__(self, method: TracIk, problem: Problem) -> None:
        self.structure = problem.structure
        self.method = method
        self.robot = problem.robot
        self.frame = single_pose(problem).frame
        self.chain = serial_chain(problem.robot, self.frame)
        self.timeout_s = method.timeout_s()
        self.solve_type = method.params["solve_type"]
        self.by_eps: dict[float, Any] = {}
        self.solver_for(problem)

    def solver_for(self, problem: Problem) -> Any:
        """The TRAC_IK object for the eps of ``problem``'s tolerances."""
        eps = self.method.eps(problem)
        solver = self.by_eps.get(eps)
        if solver is None:
            solver = tracik_solver(self.robot, self.frame, self.timeout_s, eps, self.solve_type)
            self.by_eps[eps] = solver
        return solver

    def solve(self, problem: Problem) -> Result:
        """Answer the query of ``problem``, a problem of the prepared structure."""
        import pytracik

        check_structure(problem, self.structure)
        pose = single_pose(problem)
        solver = self.solver_for(problem)
        quaternion = pin.Quaternion(pose.rotation)
        x, y, z = pose.position_m
        found = pytracik.ik(
            solver,
            self.chain.library_q(problem.q0),
            x,
            y,
            z,
            quaternion.x,
            quaternion.y,
            quaternion.z,
            quaternion.w,
        )
        code = int(found[0])
        q0 = problem.q0
        q = self.chain.robot_q(found[1:], q0) if code > 0 else np.array(q0, dtype=float)
        return Result(
            q=q,
            status=Status.CONVERGED if code > 0 else Status.MAX_ITER,
            iterations=0,
            message=OWN_LOOP_NOTE,
            info={"return_code": code},
        )
