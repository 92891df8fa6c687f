"""Small problem factories for tests (independent of the generated problem families)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from ikbench.problems import (
    Problem,
    Robot,
    StoppingRule,
    Target,
    build_paper9,
    get_robot,
    spring_rules,
)

LIMIT_RAD = 0.6


def limited_paper9() -> Robot:
    """paper9 with every joint limited to +-``LIMIT_RAD`` rad."""
    robot = build_paper9()
    model = robot.model.copy()
    model.lowerPositionLimit = np.full(model.nq, -LIMIT_RAD)
    model.upperPositionLimit = np.full(model.nq, LIMIT_RAD)
    return dataclasses.replace(robot, name="paper9-limited", model=model, _frame_ids={})


def fk(robot_name: str, q: np.ndarray, frame: str) -> pin.SE3:
    """Placement of ``frame`` at ``q`` (Pinocchio)."""
    robot = get_robot(robot_name)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.frame_id(frame)].copy()


def two_level_problem(
    seed: int,
    *,
    conflict: bool = False,
    q0_scale: float = 0.0,
    max_iter: int = 1000,
    robot_name: str = "paper9",
) -> Problem:
    """Pose target on ``ee`` (level 0), position target on ``link6_centre`` (level 1).

    Both come from one random configuration (reachable together), or, with ``conflict``,
    the level-1 target from an independent one.
    """
    robot = get_robot(robot_name)
    rng = np.random.default_rng(seed)
    q_goal = rng.uniform(-1.2, 1.2, robot.nq)
    q_other = rng.uniform(-1.2, 1.2, robot.nq) if conflict else q_goal
    ee = fk(robot_name, q_goal, "ee")
    link = fk(robot_name, q_other, "link6_centre")
    rules = spring_rules(robot.reach)
    targets = (
        Target("ee", ee.translation, ee.rotation, kf=rules.kf, km=rules.km, level=0),
        Target("link6_centre", link.translation, None, kf=1.0, km=0.0, level=1),
    )
    q0 = q_goal + rng.normal(0.0, q0_scale, robot.nq) if q0_scale else np.zeros(robot.nq)
    return Problem(
        id=f"test/{'conflict' if conflict else 'reachable'}/{seed}",
        robot=robot,
        targets=targets,
        q0=q0,
        stopping=StoppingRule(energy_tol=0.1, levels=(0,)),
        max_iter=max_iter,
        damping=rules.delta,
        family="test",
    )
