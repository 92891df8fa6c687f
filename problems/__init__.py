"""ikbench's common problem interface: robots, prioritized targets, problems, results."""

from ikbench.problems.catalog import (
    ROBOTS,
    SHIPPED_ROBOTS,
    CatalogRobot,
    FrameRoles,
    build_paper9,
    get_robot,
)
from ikbench.problems.evaluation import Evaluation, evaluate
from ikbench.problems.exceptions import (
    IkBenchError,
    ProblemDefinitionError,
    UnknownFrameError,
    UnknownRobotError,
    UnknownSuiteError,
)
from ikbench.problems.families import FAMILIES, generate, get_family
from ikbench.problems.family import Family, TaskSpec
from ikbench.problems.files import ProblemFileError, dump_problems, load_problems
from ikbench.problems.kinematics import TaskStack
from ikbench.problems.paper import paper_problems, singular_test_optimum_v1
from ikbench.problems.problem import Problem
from ikbench.problems.reference_cache import with_reference
from ikbench.problems.reference_solver import ReferenceSettings
from ikbench.problems.result import Result, Status
from ikbench.problems.robot import Robot
from ikbench.problems.robot_data import example_robot_data_dir, example_robot_urdf
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.suites import DEFAULT_SUITES, SUITES, Suite, build_suite, get_suite
from ikbench.problems.target import Target

__all__ = (
    "DEFAULT_SUITES",
    "FAMILIES",
    "ROBOTS",
    "SHIPPED_ROBOTS",
    "SUITES",
    "CatalogRobot",
    "Evaluation",
    "Family",
    "FrameRoles",
    "IkBenchError",
    "Problem",
    "ProblemDefinitionError",
    "ProblemFileError",
    "ReferenceSettings",
    "Result",
    "Robot",
    "Status",
    "StoppingRule",
    "Suite",
    "Target",
    "TaskSpec",
    "TaskStack",
    "UnknownFrameError",
    "UnknownRobotError",
    "UnknownSuiteError",
    "build_paper9",
    "build_suite",
    "dump_problems",
    "evaluate",
    "example_robot_data_dir",
    "example_robot_urdf",
    "generate",
    "get_family",
    "get_robot",
    "get_suite",
    "load_problems",
    "paper_problems",
    "singular_test_optimum_v1",
    "spring_rules",
    "with_reference",
)
