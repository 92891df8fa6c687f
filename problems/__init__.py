"""ikbench's common problem interface: robots, prioritized targets, problems, results."""

from problems.evaluation import Evaluation, evaluate
from problems.exceptions import (
    IkBenchError,
    ProblemDefinitionError,
    UnknownFrameError,
    UnknownRobotError,
    UnknownSuiteError,
)
from problems.kinematics import TaskStack
from problems.paper import paper_problems, singular_test_optimum_v1
from problems.problem import Problem
from problems.result import Result, Status
from problems.robot import Robot, estimate_reach
from problems.robots import ROBOTS, build_paper9, get_robot
from problems.springs import SpringRules, spring_rules
from problems.stopping import StoppingRule
from problems.suites import DEFAULT_SUITES, SUITES, Suite, build_suite
from problems.target import Target

__all__ = (
    "DEFAULT_SUITES",
    "ROBOTS",
    "SUITES",
    "Evaluation",
    "IkBenchError",
    "Problem",
    "ProblemDefinitionError",
    "Result",
    "Robot",
    "SpringRules",
    "Status",
    "StoppingRule",
    "Suite",
    "Target",
    "TaskStack",
    "UnknownFrameError",
    "UnknownRobotError",
    "UnknownSuiteError",
    "build_paper9",
    "build_suite",
    "estimate_reach",
    "evaluate",
    "get_robot",
    "paper_problems",
    "singular_test_optimum_v1",
    "spring_rules",
)
