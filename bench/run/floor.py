"""The Pinocchio floor of an iteration: what any method must pay per iteration on a problem,
forward kinematics and joint Jacobians (``computeJointJacobians``), then the placement and
the world-aligned Jacobian of every target frame, for the same robot and q, in the same
process. Measured once per robot and target frames in each process (cached), so that every
row can carry the floor of the machine and process its solve ran in."""

from __future__ import annotations

import time
import weakref

import numpy as np
import pinocchio as pin

from ikbench.problems import Problem, Robot
from ikbench.problems.structure_memo import LastStructure

RUN_REPEAT = 200  # passes per timing in a run (about 0.5 ms per robot and frame set)
_FLOORS: dict[tuple, float] = {}
# each robot object's floors by problem structure: a row's look-up without building the key
_BY_STRUCTURE: weakref.WeakKeyDictionary[Robot, dict[tuple, float]] = weakref.WeakKeyDictionary()


def floor_time_per_iteration(
    problem: Problem, q: np.ndarray, repeat: int = 2000, rounds: int = 5
) -> float:
    """Seconds for one Pinocchio FK + joint Jacobians + every target's frame Jacobian at q
    (the best of ``rounds`` timings of ``repeat`` passes)."""
    model = problem.robot.model
    data = model.createData()
    frame_ids = [problem.robot.frame_id(t.frame) for t in problem.targets]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    q = np.asarray(q, dtype=float)
    best = np.inf
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeat):
            pin.computeJointJacobians(model, data, q)
            for fid in frame_ids:
                pin.updateFramePlacement(model, data, fid)
                pin.getFrameJacobian(model, data, fid, lwa)
        best = min(best, (time.perf_counter() - start) / repeat)
    return best


_LAST: LastStructure[float] = LastStructure()  # the floor last asked for


def run_floor(problem: Problem) -> float:
    """The floor of ``problem``'s robot and target frames in this process (measured once)."""
    floor = _LAST.get(problem)
    return _LAST.keep(problem, _floor_of(problem)) if floor is None else floor


def _floor_of(problem: Problem) -> float:
    robot = problem.robot
    floors = _BY_STRUCTURE.setdefault(robot, {})
    floor = floors.get(problem.structure)
    if floor is None:
        frames = tuple(t.frame for t in problem.targets)
        key = (robot.name, robot.source, robot.definition(), frames)
        if key not in _FLOORS:
            _FLOORS[key] = floor_time_per_iteration(problem, problem.q0, RUN_REPEAT, rounds=3)
        floor = floors[problem.structure] = _FLOORS[key]
    return floor
