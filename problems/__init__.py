"""ikbench's common problem interface: robots, prioritized targets, problems, results."""

from problems.evaluation import Evaluation, evaluate
from problems.exceptions import (
    IkBenchError,
    ProblemDefinitionError,
    UnknownFrameError,
    UnknownRobotError,
    UnknownSuiteError,
)
from problems.files import ProblemFileError, dump_problems, load_problems
from problems.generators import FAMILY_SPECS, generate
from problems.kinematics import TaskStack
from problems.layouts import SHIPPED_ROBOTS
from problems.paper import paper_problems, singular_test_optimum_v1
from problems.problem import Problem
from problems.reference import (
    Reference,
    ReferenceSettings,
    attach_references,
    reference_for,
    solve_reference,
    with_reference,
)
from problems.result import Result, Status
from problems.robot import Robot, estimate_reach
from problems.robots import ROBOTS, build_paper9, get_robot
from problems.springs import SpringRules, spring_rules
from problems.stopping import StoppingRule
from problems.suites import DEFAULT_SUITES, SUITES, Suite, build_suite
from problems.target import Target
from problems.urdf_robots import URDF_ROBOTS, example_robot_data_dir, example_robot_urdf

__all__ = (
    "DEFAULT_SUITES",
    "FAMILY_SPECS",
    "ROBOTS",
    "SHIPPED_ROBOTS",
    "SUITES",
    "URDF_ROBOTS",
    "Evaluation",
    "IkBenchError",
    "Problem",
    "ProblemDefinitionError",
    "ProblemFileError",
    "Reference",
    "ReferenceSettings",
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
    "attach_references",
    "build_paper9",
    "build_suite",
    "dump_problems",
    "estimate_reach",
    "evaluate",
    "example_robot_data_dir",
    "example_robot_urdf",
    "generate",
    "get_robot",
    "load_problems",
    "paper_problems",
    "reference_for",
    "singular_test_optimum_v1",
    "solve_reference",
    "spring_rules",
    "with_reference",
)
