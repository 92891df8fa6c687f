"""IK methods that solve ikbench problems: one module per method in this folder; what they
are built on (protocol, driver, registry, plugins, shared building blocks) is in
:mod:`ikbench.methods.framework`."""

from ikbench.methods.dls_nullspace import DlsNullspace
from ikbench.methods.framework.driver import Step, iterate
from ikbench.methods.framework.plugins import PluginError, load_plugins
from ikbench.methods.framework.protocol import (
    Method,
    MethodParameterError,
    MethodProtocol,
    Parameter,
)
from ikbench.methods.framework.registry import (
    MethodVariant,
    UnknownMethodError,
    get_method_class,
    method_origin,
    parse_method_spec,
    register_method,
    registered_methods,
)
from ikbench.methods.hqp import Hqp
from ikbench.methods.mink_qp import MinkQp
from ikbench.methods.multiplier import Multiplier
from ikbench.methods.pink_qp import PinkQp
from ikbench.methods.rtb_gn import RtbGn
from ikbench.methods.rtb_lm import RtbLm
from ikbench.methods.rtb_nr import RtbNr
from ikbench.methods.spring import Spring
from ikbench.methods.spring_zeta import SpringZeta, next_zeta
from ikbench.methods.tracik import TracIk

BUILTIN_METHODS: tuple[type[MethodProtocol], ...] = (
    Spring,
    SpringZeta,
    Multiplier,
    DlsNullspace,
    MinkQp,
    Hqp,
    PinkQp,
    RtbLm,
    RtbNr,
    RtbGn,
    TracIk,
)
for _method in BUILTIN_METHODS:
    register_method(_method)

__all__ = (
    "BUILTIN_METHODS",
    "DlsNullspace",
    "Hqp",
    "Method",
    "MethodParameterError",
    "MethodProtocol",
    "MethodVariant",
    "MinkQp",
    "Multiplier",
    "Parameter",
    "PinkQp",
    "PluginError",
    "RtbGn",
    "RtbLm",
    "RtbNr",
    "Spring",
    "SpringZeta",
    "Step",
    "TracIk",
    "UnknownMethodError",
    "get_method_class",
    "iterate",
    "load_plugins",
    "method_origin",
    "next_zeta",
    "parse_method_spec",
    "register_method",
    "registered_methods",
)
