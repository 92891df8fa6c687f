"""IK methods that solve ikbench problems; one module per method."""

from methods.base import (
    Method,
    MethodParameterError,
    MethodProtocol,
    Parameter,
    declared_defaults,
    iterate,
    resolve_parameters,
)
from methods.dls_nullspace import DlsNullspace
from methods.hqp import Hqp
from methods.mink_qp import MinkQp
from methods.mujoco_model import MujocoConversionError, MujocoRobot, mujoco_robot
from methods.multiplier import Multiplier
from methods.plugins import PluginError, load_plugins
from methods.registry import (
    BUILTIN_METHODS,
    MethodVariant,
    UnknownMethodError,
    get_method_class,
    method_origin,
    parse_method_spec,
    register_method,
    registered_methods,
)
from methods.spring import DampedSpringStep, Spring
from methods.spring_zeta import SpringZeta, next_zeta

__all__ = (
    "BUILTIN_METHODS",
    "DampedSpringStep",
    "DlsNullspace",
    "Hqp",
    "Method",
    "MethodParameterError",
    "MethodProtocol",
    "MethodVariant",
    "MinkQp",
    "MujocoConversionError",
    "MujocoRobot",
    "Multiplier",
    "Parameter",
    "PluginError",
    "Spring",
    "SpringZeta",
    "UnknownMethodError",
    "declared_defaults",
    "get_method_class",
    "iterate",
    "load_plugins",
    "method_origin",
    "mujoco_robot",
    "next_zeta",
    "parse_method_spec",
    "register_method",
    "registered_methods",
    "resolve_parameters",
)
