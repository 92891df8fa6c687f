"""``optik``: optik (Rust, ``optik-py``): SE(3) IK as a bounded optimisation, NLopt's SLSQP
on ``f(q) = |log6(T_target^-1 T(q))|^2`` from q0, then from random configurations (its own
seeded RNG) until one run reaches ``f < tol_f`` or the time budget is spent.

**The robot.** The chain to the target frame as a URDF generated from the Pinocchio model
(:mod:`ikbench.methods.adapters.chain_file`: the chain's joints only, metres, Pinocchio's
limits, no mesh), loaded by ``optik.Robot.from_urdf_file``. Prepared once per structure
(:meth:`Optik.prepare_structure`; one optik robot per Robot object, frame and
parallelism), outside the timer. optik loads no continuous joint and draws its restarts
within the limits, so a robot with unbounded joints (``paper9``) is ``not_applicable``.

**The query.** One pose of one frame (:mod:`ikbench.methods.framework.single_pose`), the
4x4 target in metres (its rotation re-normalised, :func:`optik_target`); a position-only
pose gets ``angular_weight = 0``.

**The stopping rule, conservatively.** ``log6`` of the pose error is (v, w) with |w| the
rotation angle and the position error ``t = V(w) v``, where ``|V(w) v| <= |v|`` (the
singular values of SE(3)'s left Jacobian V are 1 and ``2 sin(|w|/2) / |w| <= 1``); so
``f < tol_f`` with ``tol_f = (margin min(P, A))^2`` gives ``|t| < margin P`` and ``|w| <
margin A`` (P, A of :func:`~ikbench.methods.framework.single_pose.norm_tolerances`,
margin :data:`~ikbench.methods.framework.single_pose.TOLERANCE_MARGIN`); with the angular
weight 0 (position only) the same holds for the position. The evaluator re-verifies.
``tol_df`` and ``tol_dx`` are off (-1): only ``tol_f`` counts as success.

**Its loop.** Restarts until ``max_time_ms`` (wall clock; the same 5 ms as TRAC-IK's
budget) or ``max_restarts`` (0: no limit); no iteration count is reported (the row's
``iterations`` is 0) and no trace exists. On failure it returns nothing and the row keeps
q0. ``parallelism`` is the number of threads its restarts run in (``set_parallelism``):
1 by default, for a single-core time; the method declares that many threads
(:meth:`Optik.threads_for`), so that the harness gives each solve its cores.

**Joint limits**: SLSQP's bounds (``joint_limits="constraint"``). optik refuses a seed
outside the limits (a Rust panic); a q0 outside them is clipped into them first.
"""

from __future__ import annotations

import math
import os
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.methods.adapters.chain_file import ChainFile, chain_file
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.interface import EVERY_SUITE, Method, MethodInfo, Parameter
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.methods.framework.single_pose import (
    TOLERANCE_MARGIN,
    norm_tolerances,
    single_pose,
)
from ikbench.problems import Problem, Result, Robot, Status

OWN_LOOP_NOTE = "own compiled loop with restarts: no iteration count, no per-iteration trace"
SOLUTION_MODES = ("speed", "quality")

_ROBOTS: weakref.WeakKeyDictionary[Robot, dict[tuple[str, int], Any]] = weakref.WeakKeyDictionary()


class OptikError(RuntimeError):
    """optik panicked (a Rust panic reaches Python as a ``BaseException``; this makes it an
    ``error`` row, not a lost worker)."""


def _call(function: Any, *args: Any) -> Any:
    try:
        return function(*args)
    except BaseException as exc:  # pyo3's PanicException derives from BaseException
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        raise OptikError(f"optik: {exc}") from None


@dataclass(frozen=True)
class BoundedCapabilities(Capabilities):
    """:class:`Capabilities` that also refuse a robot with an unbounded joint."""

    def refusal(self, problem: Problem) -> str:
        refusal = super().refusal(problem)
        if refusal:
            return refusal
        robot = problem.robot
        limits = [*robot.lower_limits.tolist(), *robot.upper_limits.tolist()]
        if not all(map(math.isfinite, limits)):  # asked before every solve: no numpy call
            return (
                f"takes bounded joints only (no continuous joint, restarts within the limits); "
                f"robot {robot.name!r} has unbounded ones"
            )
        return ""

    def refusal_is_structural(self, problem: Problem) -> bool:
        # the bounds are the robot's, part of the structure: asked once per solver group
        return self.declared_refusal_is_structural(problem)

    def summary(self) -> str:
        return super().summary() + "; bounded joints only"


def optik_robot(robot: Robot, frame: str, parallelism: int) -> Any:
    """The optik robot of ``robot``'s chain to ``frame`` (loaded once per process, Robot
    object, frame and parallelism).

    An optik robot owns a thread pool (``set_parallelism``), whose threads a forked process
    does not have: an inherited robot's ``ik`` waits for them forever (measured: a worker
    forked after the parent had loaded one hung in a futex wait). So the cache is per
    process (:func:`_forget_in_child`), and :class:`OptikSolver` loads its robot again
    when it finds itself in another process than the one that prepared it.

    Raises:
        ValueError: optik's chain has another number of joints, or other limits.
    """
    import optik

    key = (frame, parallelism)
    per_robot = _ROBOTS.setdefault(robot, {})
    if key not in per_robot:
        file = chain_file(robot, frame)
        loaded = _call(optik.Robot.from_urdf_file, str(file.path), file.base_link, file.tip_link)
        loaded.set_parallelism(parallelism)
        chain = file.chain
        if loaded.num_positions() != chain.n:
            raise ValueError(
                f"optik found {loaded.num_positions()} joints to {frame!r}, not {chain.n}"
            )
        lower, upper = (np.asarray(bound) for bound in loaded.joint_limits())
        if not (np.allclose(lower, chain.lower) and np.allclose(upper, chain.upper)):
            raise ValueError(f"optik's joint limits to {frame!r} are not Pinocchio's")
        per_robot[key] = loaded
    return per_robot[key]


def optik_tol_f(problem: Problem) -> float:
    """optik's ``tol_f`` on ``|log6|^2`` that implies the problem's rule (module docstring)."""
    position, angle = norm_tolerances(problem)
    return (TOLERANCE_MARGIN * min(position, angle)) ** 2


def optik_target(transform: np.ndarray) -> list[list[float]]:
    """A 4x4 target (m) as optik takes it: its rotation through a unit quaternion, since
    optik (nalgebra's ``try_convert``, to machine epsilon) refuses a rotation orthonormal
    only to rounding: every target of the pose suite was refused as it is; the round trip
    moves an entry by at most 1.2e-12 (measured on 400 Panda and UR5 pose targets), far
    below any tolerance."""
    target = np.array(transform, dtype=float)
    target[:3, :3] = pin.Quaternion(target[:3, :3]).normalized().toRotationMatrix()
    return target.tolist()


def _forget_in_child() -> None:
    _ROBOTS.clear()


os.register_at_fork(after_in_child=_forget_in_child)


class OptikSolver:
    """optik prepared for one structure (the optik robot of its frame, loaded again in a
    forked process: :func:`optik_robot`)."""

    split = PREPARED

    def __init__(self, params: Mapping[str, Any], problem: Problem):
        self.structure = problem.structure
        self.params = dict(params)
        self.frame = problem.targets[0].frame
        self.file: ChainFile = chain_file(problem.robot, self.frame)
        self._load(problem.robot)

    def _load(self, robot: Robot) -> None:
        self.robot = optik_robot(robot, self.frame, int(self.params["parallelism"]))
        self.pid = os.getpid()

    def _config(self, problem: Problem, position_only: bool) -> Any:
        import optik

        params = self.params
        tol_f = params["tol_f"]
        return optik.SolverConfig(
            solution_mode=params["solution_mode"],
            max_time=float(params["max_time_ms"]) / 1000.0,
            max_restarts=int(params["max_restarts"]),
            tol_f=float(optik_tol_f(problem) if tol_f == "problem" else tol_f),
            tol_df=-1.0,
            tol_dx=-1.0,
            linear_weight=[1.0, 1.0, 1.0],
            angular_weight=[0.0, 0.0, 0.0] if position_only else [1.0, 1.0, 1.0],
        )

    def solve(self, problem: Problem) -> Result:
        if self.pid != os.getpid():  # inherited through fork: its thread pool is gone
            self._load(problem.robot)
        check_structure(problem, self.structure)
        pose = single_pose(problem)
        chain = self.file.chain
        x0 = np.clip(chain.library_q(problem.q0), chain.lower, chain.upper)
        config = self._config(problem, pose.rotation is None)
        found = _call(self.robot.ik, config, optik_target(pose.transform_m), x0.tolist())
        if found is None:
            return Result(
                q=np.array(problem.q0, dtype=float),
                status=Status.MAX_ITER,
                iterations=0,
                message=OWN_LOOP_NOTE,
            )
        q_chain, cost = found
        return Result(
            q=chain.robot_q(np.asarray(q_chain, dtype=float), problem.q0),
            status=Status.CONVERGED,
            iterations=0,
            message=OWN_LOOP_NOTE,
            info={"cost": float(cost)},
        )


class Optik(Method):
    """optik (Rust): SLSQP on the SE(3) log error with restarts in a time budget."""

    name = "optik"
    description = "optik via optik-py (Rust, SLSQP on the SE(3) log error, restarts)"
    info = MethodInfo(role="peer", rank=112, suites=(EVERY_SUITE,))
    capabilities = BoundedCapabilities.single_pose(position_only=True, joint_limits="constraint")
    distributions = ("optik-py",)
    parameters = {
        "max_time_ms": Parameter(
            5.0, "time budget per solve, ms (wall clock)", minimum=0.0, exclusive_minimum=True
        ),
        "max_restarts": Parameter(0, "most restarts (0: no limit but the time)", minimum=0),
        "tol_f": Parameter(
            "problem",
            "bound on |log6|^2 (m^2, rad^2); 'problem' = implied by the stopping rule",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "solution_mode": Parameter(
            "speed", "speed: the first solution; quality: the best in the budget", SOLUTION_MODES
        ),
        "parallelism": Parameter(1, "threads optik's restarts run in", minimum=1),
    }

    @classmethod
    def threads_for(cls, params: Mapping[str, Any]) -> int:
        """The threads one solve keeps busy: ``parallelism``."""
        return int(params["parallelism"])

    def prepare_structure(self, problem: Problem) -> OptikSolver:
        """The optik robot of the problem's frame, before the timer."""
        return OptikSolver(self.params, problem)

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)
