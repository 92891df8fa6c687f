"""ikbench: a comparative benchmark of numerical prioritized inverse kinematics.

The public API; the three layers are ``ikbench.problems`` (robots, targets, problems, the
common evaluator), ``ikbench.methods`` (the IK methods and their protocol) and
``ikbench.bench`` (the harness: runs, result files, reports, the command line).

:data:`PLUGIN_API_VERSION` is the version of the method interface a plugin is written
against (``CHANGELOG.md`` says what each version changed).
"""

import warnings

from ikbench.methods import (
    EVERY_SUITE,
    PLUGIN_API_VERSION,
    FigureStyle,
    Method,
    MethodInfo,
    MethodVariant,
    Parameter,
    iterate,
    parse_method_spec,
)
from ikbench.methods.framework.driver import PluginDeprecationWarning
from ikbench.methods.framework.solver_api import MethodNotApplicableError, Solver, prepare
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

# Python shows a DeprecationWarning only when __main__ triggers it; a plugin's author should
# see the warnings about the plugin's own code in the output of the ikbench command too.
warnings.filterwarnings("default", category=PluginDeprecationWarning)

__all__ = (
    "EVERY_SUITE",
    "PLUGIN_API_VERSION",
    "FigureStyle",
    "Method",
    "MethodInfo",
    "MethodNotApplicableError",
    "MethodVariant",
    "Parameter",
    "PluginDeprecationWarning",
    "Problem",
    "Result",
    "Robot",
    "Solver",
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
    "prepare",
    "spring_rules",
)
