"""The Robotics Toolbox for Python's compiled IK solvers (``ik_LM``, ``ik_NR``, ``ik_GN``) on
ikbench problems: the robot as a Toolbox ETS, the problem's stopping rule as the Toolbox's
tolerance, and its result as a :class:`Result`.

**The robot.** The chain to the target frame (:mod:`ikbench.methods.adapters.serial_chain`:
the robot's own URDF when it holds that chain, else one generated from the Pinocchio model,
e.g. for ``paper9``; visuals and collisions left out), parsed by the Toolbox's URDF loader
(``roboticstoolbox.models.URDF.URDFRobot.URDF_file``; ``Robot.URDF`` is deprecated) into an
ETS from the root link to the tip link, in metres, with the joint limits of the Pinocchio
model. Built once per Robot object and frame, in :meth:`RtbMethod.prepare` (outside the
timer); :class:`RtbSolver` holds it, with the arguments that do not change between
queries, for every query of a structure. The Toolbox is imported on first use only (it
takes about 1.5 s); importing it downloads nothing and needs no display.

**The query.** One pose of one frame (:mod:`ikbench.methods.framework.single_pose`), in
metres; a position-only pose gets the mask ``[1, 1, 1, 0, 0, 0]``.

**The stopping rule, conservatively.** The Toolbox stops when ``E = 1/2 e^T W e < tol``,
e = [position error (m); angle-axis rotation error (rad)], W = diag(mask). With the
problem's bounds P (position error norm, m) and A (rotation angle, rad) of
:func:`~ikbench.methods.framework.single_pose.norm_tolerances`, ``tol = 1/2 (margin
min(P, A))^2`` (margin :data:`~ikbench.methods.framework.single_pose.TOLERANCE_MARGIN`)
implies both ``|p| < margin P`` and ``theta < margin A``: stricter than our rule. Its
claims are re-verified by the common evaluator all the same.

**Its loop.** ``ilimit`` (updates per search) defaults to the problem's cap, ``slimit``
(searches) to 1: a single start from q0, as every other method gets; more searches restart
from the Toolbox's own random configurations (not ikbench's seeded ones, which
``--restarts`` and ``--budget-ms`` use). The iteration count is the Toolbox's (updates over
all searches: its count minus the first search's initial evaluation); no per-iteration
trace exists. After a failed last search the Toolbox returns the random configuration
it drew for the next one, which the row then shows; its C++ draws with the C library's
``rand``, which every solve seeds with :data:`RAND_SEED` first (:func:`seed_c_rand`), so
that failed rows, too, are the same in every run and process.

**Joint limits** (``joint_limits``): the Toolbox iterates without them; at convergence it
moves revolute joints outside their range by whole turns into it and, if one still is
outside, rejects the solution (the search fails). A robot without limits (``paper9``) is
solved with ``joint_limits=False``.
"""

from __future__ import annotations

import copy
import ctypes
import io
import weakref
from typing import Any, ClassVar

import numpy as np

from ikbench.methods.adapters.kinematic_urdf import kinematic_urdf
from ikbench.methods.adapters.serial_chain import SerialChain, serial_chain
from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.interface import Method, Parameter
from ikbench.methods.framework.prepared import PREPARED, check_structure
from ikbench.methods.framework.single_pose import (
    TOLERANCE_MARGIN,
    norm_tolerances,
    single_pose,
)
from ikbench.problems import Problem, Result, Robot, Status

OWN_LOOP_NOTE = "own compiled loop: iterations are the library's, no per-iteration trace"
POSITION_MASK = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
FULL_MASK = np.ones(6)

RTB_CAPABILITIES = Capabilities.single_pose(
    position_only=True, joint_limits="reject", continuous=True
)

RAND_SEED = 0  # the C library's rand() before every solve: the Toolbox's draws repeat


def _c_library() -> Any:
    try:
        return ctypes.CDLL(None)  # the process's C library (Linux, macOS)
    except OSError:  # pragma: no cover - Windows
        return ctypes.cdll.msvcrt


_LIBC = _c_library()


def seed_c_rand(seed: int = RAND_SEED) -> None:
    """Seed the C library's ``rand`` (the Toolbox's C++ random restarts and returns)."""
    _LIBC.srand(ctypes.c_uint(seed))


# imported at the first solve (0.5-1.4 s): a run imports it before it forks its workers
RTB_IMPORTS = ("roboticstoolbox", "roboticstoolbox.models.URDF.URDFRobot")

_ETS: weakref.WeakKeyDictionary[Robot, dict[str, Any]] = weakref.WeakKeyDictionary()


def build_ets(chain: SerialChain) -> Any:
    """The Toolbox ETS of a chain, root link to tip link, metres, Pinocchio's limits."""
    import roboticstoolbox as rtb
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file

    elinks, name, _ = URDF_file(io.StringIO(kinematic_urdf(chain.urdf_text)))
    ets = rtb.Robot(elinks, name=name).ets(start=chain.base_link, end=chain.tip_link)
    if ets.n != chain.n:
        raise ValueError(f"the Toolbox found {ets.n} joints to {chain.tip_link!r}, not {chain.n}")
    ets = _indexed_from_zero(ets)
    if np.all(np.isfinite(chain.lower)) and np.all(np.isfinite(chain.upper)):
        ets.qlim = np.vstack([chain.lower, chain.upper])
    return ets


def _indexed_from_zero(ets: Any) -> Any:
    """The ETS with its joints indexed 0 ... n-1 in chain order.

    A sub-chain of a larger URDF (g1's arm after its waist) keeps the whole robot's joint
    indices (12 ... 21 of 29); the Toolbox's Python ``fkine`` ignores them, but its C++
    solvers read ``q[jindex]``, past the end of the chain's q: wrong steps or a crash.
    """
    import roboticstoolbox as rtb

    elements = [copy.deepcopy(element) for element in ets]
    for index, element in enumerate(e for e in elements if e.isjoint):
        element.jindex = index
    return rtb.ETS(elements)  # type: ignore[operator]  # the Toolbox's stubs call ETS a module


def rtb_ets(robot: Robot, frame: str) -> Any:
    """The ETS of ``robot`` to ``frame`` (built once per Robot object and frame)."""
    per_robot = _ETS.setdefault(robot, {})
    if frame not in per_robot:
        per_robot[frame] = build_ets(serial_chain(robot, frame))
    return per_robot[frame]


def rtb_tolerance(problem: Problem) -> float:
    """The Toolbox's ``tol`` on E that implies the problem's rule (module docstring)."""
    position, angle = norm_tolerances(problem)
    return 0.5 * (TOLERANCE_MARGIN * min(position, angle)) ** 2


def loop_parameters() -> dict[str, Parameter]:
    """The parameters every Toolbox solver shares."""
    return {
        "ilimit": Parameter(
            "problem", "updates per search; 'problem' = the problem's iteration cap", minimum=1
        ),
        "slimit": Parameter(
            1, "searches (1: single start from q0; more: the Toolbox's random restarts)", minimum=1
        ),
        "tol": Parameter(
            "problem",
            "bound on E = 1/2 |e|^2 (m^2, rad^2); 'problem' = implied by the stopping rule",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        "joint_limits": Parameter(
            True, "reject a converged q outside the limits (after whole-turn wrapping)"
        ),
    }


def pinv_parameters() -> dict[str, Parameter]:
    """The pseudo-inverse parameters of ``ik_NR`` and ``ik_GN``."""
    return {
        "pinv": Parameter(True, "use the pseudo-inverse (the Toolbox's default)"),
        "pinv_damping": Parameter(
            0.0, "damping of the pseudo-inverse's singular values, unitless", minimum=0.0
        ),
    }


class RtbMethod(Method):
    """One of the Toolbox's compiled solvers; subclasses name it and pass its arguments."""

    capabilities: ClassVar[Capabilities] = RTB_CAPABILITIES
    distributions: ClassVar[tuple[str, ...]] = ("roboticstoolbox-python",)
    solver: ClassVar[str] = ""

    def prepare(self, problem: Problem) -> None:
        """The ETS of the problem's frame (built once per Robot object and frame)."""
        rtb_ets(problem.robot, problem.targets[0].frame)

    def solver_arguments(self) -> dict[str, Any]:
        """The solver's own arguments (k, method, pinv, ...): by default the pseudo-inverse
        parameters, when the method declares them."""
        if "pinv" not in self.params:
            return {}
        return {
            "pinv": bool(self.params["pinv"]),
            "pinv_damping": float(self.params["pinv_damping"]),
        }

    def prepare_structure(self, problem: Problem) -> RtbSolver:
        """The Toolbox solver prepared for the structure of ``problem`` (:class:`RtbSolver`)."""
        return RtbSolver(self, problem)

    def solve(self, problem: Problem) -> Result:
        return self.prepare_structure(problem).solve(problem)


class RtbSolver:
    """A Toolbox solver prepared for one problem structure: the ETS of the chain to the
    target frame, the chain's coordinate maps and the arguments that do not depend on the
    query (mask, searches, joint limits, the solver's own) are built once; a query passes
    its pose, q0, cap and tolerance. The Toolbox keeps no state between calls but the C
    library's ``rand``, which every query seeds (:func:`seed_c_rand`).

    Attributes:
        split: :data:`~ikbench.methods.framework.prepared.PREPARED`.
    """

    split = PREPARED

    def __init__(self, method: RtbMethod, problem: Problem) -> None:
        self.structure = problem.structure
        self.frame = single_pose(problem).frame
        robot = problem.robot
        self.chain = serial_chain(robot, self.frame)
        self.ik = getattr(rtb_ets(robot, self.frame), method.solver)
        has_rotation = any(t.rotation is not None for t in problem.targets)
        self.ilimit = method.params["ilimit"]
        self.tol = method.params["tol"]
        self.arguments = {
            "slimit": int(method.params["slimit"]),
            "mask": FULL_MASK if has_rotation else POSITION_MASK,
            "joint_limits": bool(method.params["joint_limits"] and robot.has_limits),
            **method.solver_arguments(),
        }

    def solve(self, problem: Problem) -> Result:
        """Answer the query of ``problem``, a problem of the prepared structure."""
        check_structure(problem, self.structure)
        pose = single_pose(problem)
        ilimit, tol = self.ilimit, self.tol
        seed_c_rand()
        solution = self.ik(
            pose.transform_m,
            q0=self.chain.library_q(problem.q0),
            ilimit=int(problem.max_iter if ilimit == "problem" else ilimit),
            tol=float(rtb_tolerance(problem) if tol == "problem" else tol),
            **self.arguments,
        )
        return Result(
            q=self.chain.robot_q(solution.q, problem.q0),
            status=Status.CONVERGED if solution.success else Status.MAX_ITER,
            iterations=max(0, int(solution.iterations) - 1),
            message=OWN_LOOP_NOTE,
            info={"searches": int(solution.searches), "residual": float(solution.residual)},
        )
