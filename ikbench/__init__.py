"""ikbench: a comparative benchmark of numerical prioritized inverse kinematics.

The public API; the three layers are ``ikbench.problems`` (robots, targets, problems, the
common evaluator), ``ikbench.methods`` (the IK methods and their protocol) and
``ikbench.bench`` (the harness: runs, result files, reports, the command line).
"""

from ikbench.methods import Method, MethodVariant, Parameter, iterate, parse_method_spec
from ikbench.problems import (
    Problem,
    Result,
    Robot,
    Status,
    StoppingRule,
    Target,
    TaskStack,
    build_suite,
    evaluate,
    get_robot,
    load_problems,
    spring_rules,
)

__all__ = (
    "Method",
    "MethodVariant",
    "Parameter",
    "Problem",
    "Result",
    "Robot",
    "Status",
    "StoppingRule",
    "Target",
    "TaskStack",
    "build_suite",
    "evaluate",
    "get_robot",
    "iterate",
    "load_problems",
    "parse_method_spec",
    "spring_rules",
)
