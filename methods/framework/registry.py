"""The one registry of methods: discovery in modules, registration, finding methods by name,
and parsing variant specs such as ``multiplier:alpha=0.5``.

Built-in methods and plugins are found the same way (:func:`register_module_methods`): a
module exposes its methods as a sequence ``IKBENCH_METHODS`` of classes, or else every class
*defined in the module* that has ``name``, ``parameters`` and ``solve`` is a method. The
built-ins are every module of the package ``ikbench.methods`` (one module per method, its
subpackages left out), registered by :func:`load_builtin_methods` when that package is
imported; so adding a method is adding its module. Plugins come through
:mod:`ikbench.methods.framework.plugins`.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import ModuleType
from typing import Any

from ikbench.methods.framework.interface import (
    MethodInfo,
    MethodParameterError,
    MethodProtocol,
    declared_defaults,
    method_distributions,
    method_info,
    resolve_parameters,
)
from ikbench.problems.exceptions import IkBenchError

BUILTIN_PACKAGE = "ikbench.methods"
EXPLICIT_LIST = "IKBENCH_METHODS"
_FORBIDDEN_IN_NAMES = frozenset(":,=; \t\n")


class UnknownMethodError(IkBenchError, KeyError):
    """No registered method has the requested name."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown method"


class PluginError(IkBenchError):
    """A plugin (or a built-in method module) could not be loaded; the message names it."""


_registry: dict[str, type[MethodProtocol]] = {}  # filled by ikbench.methods, then plugins
_origins: dict[str, str] = {}  # method name -> plugin that registered it (built-ins: none)


def registered_methods() -> dict[str, type[MethodProtocol]]:
    """All methods known in this process, by name, in the order of their declared
    :attr:`~ikbench.methods.framework.interface.MethodInfo.rank` (unranked ones after, in
    registration order: built-ins by module name, then plugins as loaded)."""
    ordered = sorted(_registry.items(), key=lambda item: method_info(item[1]).rank)
    return dict(ordered)


def registry_signature() -> tuple[int, int]:
    """A cheap value that changes when a method is registered (or the registry replaced):
    what a cache of :func:`registered_methods` checks."""
    return id(_registry), len(_registry)


def register_method(method_cls: Any, *, origin: str = "") -> None:
    """Add a method class to the registry; duplicate names are refused."""
    name = getattr(method_cls, "name", None)
    if not isinstance(name, str) or not name:
        raise MethodParameterError(f"method {origin or method_cls!r} declares no name")
    if name in _registry and _registry[name] is not method_cls:
        raise MethodParameterError(
            f"method name {name!r} from {origin or method_cls!r} already exists"
        )
    _registry[name] = method_cls
    _origins.setdefault(name, origin)


def method_origin(name: str) -> str:
    """The plugin that registered method ``name`` (``''`` for built-ins and unknown names)."""
    return _origins.get(name, "")


def check_method_class(obj: Any, origin: str) -> None:
    """Refuse ``obj`` unless it follows the method interface.

    Args:
        obj: The candidate method class.
        origin: The plugin or module it came from, for the message.

    Raises:
        PluginError: ``obj`` is not a class, has no usable ``name``, no ``parameters``
            mapping, no callable ``solve``, an ``info`` that is not a
            :class:`~ikbench.methods.framework.interface.MethodInfo`, or a constructor that
            does not take its declared parameters as keyword arguments.
    """
    where = f"plugin {origin}: {getattr(obj, '__qualname__', repr(obj))}"
    if not inspect.isclass(obj):
        raise PluginError(f"{where} is not a class (a method is a class: name, parameters, solve)")
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name.strip():
        raise PluginError(f"{where} has no method name (a non-empty str attribute 'name')")
    if _FORBIDDEN_IN_NAMES & set(name):
        raise PluginError(
            f"{where}: method name {name!r} may not contain ':', ',', '=', ';' or spaces"
        )
    parameters = getattr(obj, "parameters", None)
    if not isinstance(parameters, Mapping) or not all(isinstance(k, str) for k in parameters):
        raise PluginError(f"{where}: 'parameters' must be a mapping of names to defaults")
    if not callable(getattr(obj, "solve", None)):
        raise PluginError(f"{where} has no solve(problem) method")
    info = getattr(obj, "info", None)
    if info is not None and not isinstance(info, MethodInfo):
        raise PluginError(f"{where}: 'info' must be an ikbench.MethodInfo, got {info!r}")
    try:
        inspect.signature(obj).bind(**declared_defaults(obj))
    except TypeError as exc:
        raise PluginError(
            f"{where}: the constructor must accept the declared parameters "
            f"({', '.join(parameters) or 'none'}) as keyword arguments: {exc}"
        ) from None
    except ValueError:  # no introspectable signature (e.g. a C extension): let it be
        pass


def methods_in_module(module: ModuleType, origin: str) -> list[type]:
    """The method classes a module exposes (``IKBENCH_METHODS``, else discovery)."""
    explicit = getattr(module, EXPLICIT_LIST, None)
    if explicit is not None:
        if isinstance(explicit, str | bytes) or not isinstance(explicit, Iterable):
            raise PluginError(f"plugin {origin}: {EXPLICIT_LIST} must be a list of method classes")
        found = list(explicit)
    else:
        found = [
            obj
            for _, obj in inspect.getmembers(module, inspect.isclass)
            if obj.__module__ == module.__name__
            and all(hasattr(obj, attr) for attr in ("name", "parameters", "solve"))
        ]
    if not found:
        raise PluginError(
            f"plugin {origin} defines no method (a class with name, parameters and solve, "
            f"or a {EXPLICIT_LIST} list)"
        )
    return found


def register_classes(classes: Sequence[Any], origin: str, *, plugin: bool = True) -> list[str]:
    """Check each class against the interface and register it; the method names.

    Args:
        classes: Method classes.
        origin: Where they come from, for messages (and :func:`method_origin` of a plugin).
        plugin: False for the built-in methods (their origin is ``''``).

    Raises:
        PluginError: A class breaks the interface or reuses a registered name.
    """
    for cls in classes:
        check_method_class(cls, origin)
    names = []
    for cls in classes:
        name = cls.name
        if name in _registry and _registry[name] is not cls:
            known = _registry[name]
            other = method_origin(name)
            raise PluginError(
                f"plugin {origin}: method name {name!r} already exists "
                f"({'plugin ' + other if other else 'built-in method'}"
                f" {getattr(known, '__module__', '?')}.{known.__qualname__})"
            )
        register_method(cls, origin=origin if plugin else "")
        names.append(name)
    return names


def register_module_methods(module: ModuleType, origin: str, *, plugin: bool = True) -> list[str]:
    """Register the methods ``module`` exposes (:func:`methods_in_module`); their names."""
    return register_classes(methods_in_module(module, origin), origin, plugin=plugin)


def builtin_module_names() -> list[str]:
    """The method modules of :data:`BUILTIN_PACKAGE`: every module of it (not its
    subpackages, not names starting with ``_``), sorted by name."""
    package = importlib.import_module(BUILTIN_PACKAGE)
    found = pkgutil.iter_modules(package.__path__)
    names = sorted(m.name for m in found if not m.ispkg and not m.name.startswith("_"))
    return [f"{BUILTIN_PACKAGE}.{name}" for name in names]


def load_builtin_methods() -> list[str]:
    """Import every built-in method module and register its methods; their names."""
    names: list[str] = []
    for module_name in builtin_module_names():
        module = importlib.import_module(module_name)
        names += register_module_methods(module, f"module {module_name!r}", plugin=False)
    return names


def builtin_methods() -> dict[str, type[MethodProtocol]]:
    """The built-in methods (no plugin), in :func:`registered_methods` order."""
    return {name: cls for name, cls in registered_methods().items() if not _origins.get(name)}


def get_method_class(name: str) -> type[MethodProtocol]:
    """The method class called ``name``."""
    try:
        return _registry[name]
    except KeyError:
        raise UnknownMethodError(
            f"unknown method {name!r}; registered: {', '.join(sorted(_registry))}"
        ) from None


@dataclass(frozen=True)
class MethodVariant:
    """A method with resolved parameter values: one column of a comparison.

    Attributes:
        name: Method name.
        params: Every declared parameter with its value (defaults filled in).
        overrides: Only the parameters the user set.
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def create(self) -> MethodProtocol:
        """A fresh method instance with these parameters."""
        return get_method_class(self.name)(**dict(self.params))

    @property
    def non_default(self) -> tuple[str, ...]:
        """Names of the parameters whose value differs from the declared default, sorted."""
        defaults = declared_defaults(get_method_class(self.name))
        return tuple(sorted(k for k, v in self.params.items() if defaults.get(k) != v))

    @property
    def distributions(self) -> tuple[str, ...]:
        """The distributions this variant's rows depend on beyond the harness's own
        (:func:`ikbench.methods.framework.interface.method_distributions`)."""
        return method_distributions(get_method_class(self.name), self.params)

    @cached_property
    def params_key(self) -> tuple[tuple[str, Any], ...]:
        """Every parameter value as a sorted, hashable tuple (a value that cannot be hashed,
        e.g. a list, as its ``repr``): what keys a prepared solver, made once per variant
        (a run's jobs share their variant objects, and a variant's values are set when it
        is made) instead of at every look-up (about 2 us a job, three times a solve)."""
        return tuple(sorted((k, _hashable(v)) for k, v in self.params.items()))

    @property
    def label(self) -> str:
        """``name`` or ``name:key=value,...`` with only the overridden parameters."""
        if not self.overrides:
            return self.name
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in sorted(self.overrides.items()))


def _hashable(value: Any) -> Any:
    """``value``, or its ``repr`` when it cannot be hashed (a list parameter)."""
    try:
        hash(value)
    except TypeError:
        return repr(value)
    return value


def _parse_value(text: str, default: Any) -> Any:
    if isinstance(default, bool):
        lowered = text.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected a boolean, got {text!r}")
    if isinstance(default, int | float):
        try:
            return int(text) if isinstance(default, int) else float(text)
        except ValueError:
            return text  # a word: Parameter.check accepts it only where declared
    if isinstance(default, str):
        try:  # 'problem'-style defaults may be overridden by a number
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            return text
        return value if isinstance(value, int | float) and not isinstance(value, bool) else text
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_method_spec(spec: str) -> MethodVariant:
    """Parse ``name`` or ``name:key=value,key=value`` into a :class:`MethodVariant`."""
    name, _, rest = spec.partition(":")
    name = name.strip()
    method_cls = get_method_class(name)
    defaults = declared_defaults(method_cls)
    overrides: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep:
            raise MethodParameterError(f"{spec!r}: expected key=value, got {item!r}")
        if key not in defaults:
            raise MethodParameterError(
                f"{spec!r}: method {name!r} has no parameter {key!r}; "
                f"declared: {', '.join(defaults) or 'none'}"
            )
        if key in overrides:  # the last one would win silently: a typo, or two variants
            raise MethodParameterError(
                f"{spec!r}: parameter {key!r} is given twice (one variant per spec: "
                f"give --method again for another value)"
            )
        try:
            overrides[key] = _parse_value(text.strip(), defaults[key])
        except ValueError as exc:
            raise MethodParameterError(f"{spec!r}: {key}: {exc}") from None
    params = resolve_parameters(method_cls, overrides)
    return MethodVariant(name=name, params=params, overrides=overrides)
