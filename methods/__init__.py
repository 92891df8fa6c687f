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
from methods.multiplier import Multiplier
from methods.registry import (
    BUILTIN_METHODS,
    MethodVariant,
    UnknownMethodError,
    get_method_class,
    parse_method_spec,
    register_method,
    registered_methods,
)
from methods.spring import DampedSpringStep, Spring
from methods.spring_zeta import SpringZeta, next_zeta

__all__ = (
    "BUILTIN_METHODS",
    "DampedSpringStep",
    "Method",
    "MethodParameterError",
    "MethodProtocol",
    "MethodVariant",
    "Multiplier",
    "Parameter",
    "Spring",
    "SpringZeta",
    "UnknownMethodError",
    "declared_defaults",
    "get_method_class",
    "iterate",
    "next_zeta",
    "parse_method_spec",
    "register_method",
    "registered_methods",
    "resolve_parameters",
)
