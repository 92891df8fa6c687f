"""The paper's experiment (Section 6): four tests and the singular-configuration test."""

from __future__ import annotations

import numpy as np

from ikbench.problems.catalog import get_robot
from ikbench.problems.problem import Problem
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.target import Target

# Eq. 39 and 42: the end effector's z axis points along world +x (a pitch of +90 deg).
PAPER_R1 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
PAPER_P1_MM = np.array([1200.0, 0.0, 1000.0])  # Eq. 39
PAPER_P2_MM = {  # Eq. 40
    "test1": np.array([600.0, 0.0, 200.0]),
    "test2": np.array([600.0, 0.0, 800.0]),
    "test3": np.array([600.0, 0.0, 1200.0]),
    "test4": np.array([600.0, 0.0, 1600.0]),
}
SINGULAR_P1_MM = np.array([1800.0, 0.0, 400.0])  # Eq. 42
SINGULAR_P2_MM = np.array([600.0, 0.0, 1600.0])  # Eq. 43
PAPER_ENERGY_TOL = 0.1  # V1 < 0.1 (Section 6.1), mm^2 with K1f = 1
PAPER_MAX_ITER = 1000
LOW_PRIORITY_FRAME = "link6_centre"


def singular_test_optimum_v1(reach_from_joint2_mm: float = 1600.0) -> float:
    """The true minimum V1* of the singular test (Eq. 42), in mm^2 (K1f = 1).

    Joint 1 only yaws, so the end effector is at most 1600 mm (links 3-10) from joint 2 at
    (0, 0, 400) mm; the target (1800, 0, 400) mm is 1800 mm from it, so the position error
    is at least 200 mm (triangle inequality). The arm stretched horizontally along +x attains
    exactly 200 mm with its tip z axis along +x, which is the desired orientation R1 (the
    roll joints set the remaining angle), so the orientation error can be 0 at the same time:
    V1* = 1/2 K1f 200^2 = 20000.
    """
    gap = float(np.linalg.norm(SINGULAR_P1_MM - np.array([0.0, 0.0, 400.0]))) - reach_from_joint2_mm
    return 0.5 * 1.0 * gap**2


def _paper_problem(name: str, p1: np.ndarray, p2: np.ndarray, tags: tuple[str, ...]) -> Problem:
    robot = get_robot("paper9")
    rules = spring_rules(robot.reach)  # L = 2000 mm: K1f = 1, K1m = L^2/pi, delta (Eq. 38)
    targets = (
        Target("ee", p1, PAPER_R1, kf=rules.kf, km=rules.km, level=0, name="target1"),
        Target(LOW_PRIORITY_FRAME, p2, None, kf=1.0, km=0.0, level=1, name="target2"),  # Eq. 37
    )
    reference = (singular_test_optimum_v1(), None) if "singular" in tags else None
    return Problem(
        id=f"paper/{name}",
        robot=robot,
        targets=targets,
        q0=np.zeros(robot.nq),  # straight up: a singular configuration
        stopping=StoppingRule(energy_tol=PAPER_ENERGY_TOL, levels=(0,)),
        max_iter=PAPER_MAX_ITER,
        damping=rules.delta,
        family="paper",
        tags=("paper", *tags),
        reference_level_energy=reference,
        description=f"p1={p1.tolist()} mm, p2={p2.tolist()} mm",
    )


def paper_problems() -> list[Problem]:
    """Tests 1-4 (Eq. 39-40) and the singular test (Eq. 42-43), in that order."""
    tests = [_paper_problem(name, PAPER_P1_MM, p2, (name,)) for name, p2 in PAPER_P2_MM.items()]
    singular = _paper_problem(
        "singular", SINGULAR_P1_MM, SINGULAR_P2_MM, ("singular", "unreachable")
    )
    return [*tests, singular]
