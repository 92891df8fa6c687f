"""``pybullet``: pybullet's ``calculateInverseKinematics`` (Bullet's damped least squares,
``IK_DLS``), in DIRECT mode (no display, no physics step), one full pose or a position of
one frame.

**The robot.** The chain to the target frame as a URDF generated from the Pinocchio model
(:mod:`ikbench.methods.adapters.chain_file`: the chain's joints only, metres, Pinocchio's
limits, no mesh, no inertial element), loaded with a fixed base into the process's one
pybullet client (:func:`pybullet_client`). Prepared once per structure
(:meth:`Pybullet.prepare_structure`; one body per Robot object and frame), outside the
timer.

**Its kinematics is single precision.** pybullet's forward kinematics of that body agrees
with Pinocchio's only to about 1e-7 (measured: 3e-8 m, 1.5e-7 rad on Panda, UR5, g1 and
paper9 — the rotation of sqrt(1/2) comes back as float32's 0.70710677), not the 1e-9 the
other peers meet; its tests check 1e-6 (:data:`FK_AGREEMENT`). That is a hundredth of the
pose suite's 1e-5 m / 1e-5 rad, so it does not decide a row, but the method is left out of
the default suites: it runs where ``--method pybullet`` names it.

**The query.** One pose of one frame (:mod:`ikbench.methods.framework.single_pose`), in
metres; a position-only pose is asked without ``targetOrientation``. The start is q0
(``currentPositions``).

**The stopping rule, conservatively.** pybullet iterates at most ``maxNumIterations``
times and stops early once its residual, which measures the *position* alone, is below
``residualThreshold`` (m or m^2: pybullet does not say which; both are implied by
``(margin P)^2`` for P < 1 m, with P the position bound of
:func:`~ikbench.methods.framework.single_pose.norm_tolerances` and margin
:data:`~ikbench.methods.framework.single_pose.TOLERANCE_MARGIN`). As pybullet reports
neither its iterations nor whether it met the threshold, the adapter claims convergence
when pybullet's own forward kinematics of the returned q is within ``margin P`` and
``margin A`` (rotation angle); the common evaluator re-verifies every claim.

**Its loop**: ``maxNumIterations`` defaults to the problem's cap; no iteration count is
reported (the row's ``iterations`` is 0) and no trace exists. ``jointDamping`` (the DLS
damping of every joint, unitless) defaults to the measured :data:`MEASURED_DAMPING`:
without it (pybullet's own damping) the iterations stall short of these tolerances (0 of
30 Panda and 0 of 30 UR5 poses within 100 iterations; 1e-4: 22 and 28 of 30; 0.1: 23 and
21 of 50).

**Joint limits** are ignored by pybullet's plain DLS; ``null_space=True`` passes the
model's limits, their ranges and q0 as the rest pose to its null-space variant, which
only pulls towards the rest pose (limits are not enforced) and, measured on the same 30
poses, met none of them within 100 iterations; hence off by default, and
``joint_limits="ignore"`` (the evaluator reports any violation).
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ikbench.methods.adapters.chain_file import ChainFile, chain_file
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.interface import Method, MethodInfo, Parameter
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.methods.framework.single_pose import (
    TOLERANCE_MARGIN,
    norm_tolerances,
    single_pose,
)
from ikbench.methods.tracik import _quiet
from ikbench.problems import Problem, Result, Robot, Status

OWN_LOOP_NOTE = "own compiled loop: no iteration count, no per-iteration trace"
MEASURED_DAMPING = 1e-4  # module docstring: pybullet's own damping stalls at our tolerances
FK_AGREEMENT = 1e-6  # m and rad: pybullet's kinematics is single precision (docstring)

_CLIENT: dict[int, int] = {}  # process id -> its pybullet client
_BODIES: weakref.WeakKeyDictionary[Robot, dict[str, int]] = weakref.WeakKeyDictionary()


def pybullet_client() -> int:
    """This process's pybullet client, DIRECT mode (connected on first use; a forked
    worker connects its own)."""
    import pybullet

    pid = os.getpid()
    if pid not in _CLIENT:
        _CLIENT.clear()
        _BODIES.clear()
        with _quiet():
            _CLIENT[pid] = pybullet.connect(pybullet.DIRECT)
    return _CLIENT[pid]


def pybullet_body(robot: Robot, frame: str) -> int:
    """The body of ``robot``'s chain to ``frame`` in this process's client (loaded once per
    Robot object and frame)."""
    import pybullet

    client = pybullet_client()
    per_robot = _BODIES.setdefault(robot, {})
    if frame not in per_robot:
        path = chain_file(robot, frame).path
        with _quiet():  # the URDF importer warns about every link without an inertial
            per_robot[frame] = pybullet.loadURDF(
                str(path), useFixedBase=True, physicsClientId=client
            )
    return per_robot[frame]


class PybulletChain:
    """A chain loaded into pybullet: its body, the joints it moves and its tip link.

    Args:
        robot: The robot.
        frame: The tip frame.

    Raises:
        ValueError: pybullet's body does not have the chain's joints.
    """

    def __init__(self, robot: Robot, frame: str):
        import pybullet

        self.client = pybullet_client()
        self.body = pybullet_body(robot, frame)
        self.file: ChainFile = chain_file(robot, frame)
        infos = [
            pybullet.getJointInfo(self.body, index, physicsClientId=self.client)
            for index in range(pybullet.getNumJoints(self.body, physicsClientId=self.client))
        ]
        by_name = {info[1].decode(): index for index, info in enumerate(infos)}
        movable = [index for index, info in enumerate(infos) if info[2] != pybullet.JOINT_FIXED]
        self.joints = [by_name[name] for name in self.file.joint_names]
        if self.joints != movable:
            raise ValueError(f"pybullet's body of {frame!r} moves other joints than the chain")
        tips = [i for i, info in enumerate(infos) if info[12].decode() == self.file.tip_link]
        if len(tips) != 1:
            raise ValueError(f"pybullet's body has no link {self.file.tip_link!r}")
        self.tip = tips[0]

    def set_q(self, q_chain: np.ndarray) -> None:
        """Set the body's joints (rad, m)."""
        import pybullet

        for joint, value in zip(self.joints, q_chain, strict=True):
            pybullet.resetJointState(self.body, joint, float(value), physicsClientId=self.client)

    def tip_pose(self, q_chain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """pybullet's world pose of the tip link at ``q_chain``: position (m), rotation."""
        import pybullet

        self.set_q(q_chain)
        state = pybullet.getLinkState(
            self.body, self.tip, computeForwardKinematics=True, physicsClientId=self.client
        )
        rotation = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rotation


class PybulletSolver:
    """pybullet's IK prepared for one structure (the body of its frame)."""

    split = PREPARED

    def __init__(self, params: Mapping[str, Any], problem: Problem):
        self.structure = problem.structure
        self.params = dict(params)
        self.frame = problem.targets[0].frame
        self.chain = PybulletChain(problem.robot, self.frame)

    def _arguments(self, problem: Problem, q0: np.ndarray) -> dict[str, Any]:
        chain, params = self.chain.file.chain, self.params
        iterations = params["max_iterations"]
        threshold = params["residual_threshold"]
        position, _ = norm_tolerances(problem)
        arguments: dict[str, Any] = {
            "currentPositions": q0.tolist(),
            "maxNumIterations": int(problem.max_iter if iterations == "problem" else iterations),
            "residualThreshold": float(
                (TOLERANCE_MARGIN * position) ** 2 if threshold == "problem" else threshold
            ),
            "jointDamping": [float(params["joint_damping"])] * chain.n,
            "physicsClientId": self.chain.client,
        }
        if params["null_space"]:
            big = 1e3  # pybullet wants finite numbers; a joint without limits gets a wide range
            lower = np.nan_to_num(chain.lower, neginf=-big)
            upper = np.nan_to_num(chain.upper, posinf=big)
            arguments.update(
                lowerLimits=lower.tolist(),
                upperLimits=upper.tolist(),
                jointRanges=(upper - lower).tolist(),
                restPoses=q0.tolist(),
            )
        return arguments

    def solve(self, problem: Problem) -> Result:
        import pybullet

        check_structure(problem, self.structure)
        pose = single_pose(problem)
        chain = self.chain.file.chain
        q0 = chain.library_q(problem.q0)
        orientation = {}
        if pose.rotation is not None:
            orientation["targetOrientation"] = pin.Quaternion(pose.rotation).coeffs().tolist()
        found = pybullet.calculateInverseKinematics(
            self.chain.body,
            self.chain.tip,
            pose.position_m.tolist(),
            **orientation,
            **self._arguments(problem, q0),
        )
        q_chain = np.asarray(found, dtype=float)
        position, rotation = self.chain.tip_pose(q_chain)
        position_error = float(np.linalg.norm(position - pose.position_m))
        angle = 0.0
        if pose.rotation is not None:
            angle = float(np.linalg.norm(pin.log3(pose.rotation.T @ rotation)))
        bound_position, bound_angle = norm_tolerances(problem)
        met = (
            position_error < TOLERANCE_MARGIN * bound_position
            and angle < TOLERANCE_MARGIN * bound_angle
        )
        return Result(
            q=chain.robot_q(q_chain, problem.q0),
            status=Status.CONVERGED if met else Status.MAX_ITER,
            iterations=0,
            message=OWN_LOOP_NOTE,
            info={"position_error_m": position_error, "angle_rad": angle},
        )


class Pybullet(Method):
    """pybullet's calculateInverseKinematics (damped least squares), one pose, own loop."""

    name = "pybullet"
    description = "pybullet calculateInverseKinematics (Bullet DLS, DIRECT mode), one pose"
    info = MethodInfo(role="peer", rank=115)  # no default suite: FK agrees to 1e-7 only
    capabilities = Capabilities.single_pose(
        position_only=True, joint_limits="ignore", continuous=True
    )
    distributions = ("pybullet",)
    parameters = {
        "max_iterations": Parameter(
            "problem", "maxNumIterations; 'problem' = the problem's iteration cap", minimum=1
        ),
        "residual_threshold": Parameter(
            "problem",
            "residualThreshold (position residual); 'problem' = (margin P)^2, P in m",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "joint_damping": Parameter(
            MEASURED_DAMPING,
            "jointDamping of every joint, unitless (measured default; docs/peers.md)",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "null_space": Parameter(
            False, "pybullet's null-space variant: limits, ranges, rest pose q0"
        ),
    }

    def prepare_structure(self, problem: Problem) -> PybulletSolver:
        """The body of the problem's frame in this process's client, before the timer."""
        return PybulletSolver(self.params, problem)

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)
