"""Finding methods by name and parsing variant specs such as ``multiplier:alpha=0.5``."""

from __future__ import annotations

import ast
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ikbench.methods.framework.protocol import (
    MethodParameterError,
    MethodProtocol,
    declared_defaults,
    method_distributions,
    resolve_parameters,
)
from ikbench.problems.exceptions import IkBenchError


class UnknownMethodError(IkBenchError, KeyError):
    """No registered method has the requested name."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown method"


_registry: dict[str, type[MethodProtocol]] = {}  # filled by ikbench.methods, then plugins
_origins: dict[str, str] = {}  # method name -> plugin that registered it (built-ins: none)


def registered_methods() -> dict[str, type[MethodProtocol]]:
    """All methods known in this process, by name (built-ins first, then plugins)."""
    return dict(_registry)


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
        (:func:`ikbench.methods.framework.protocol.method_distributions`)."""
        return method_distributions(get_method_class(self.name), self.params)

    @property
    def label(self) -> str:
        """``name`` or ``name:key=value,...`` with only the overridden parameters."""
        if not self.overrides:
            return self.name
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in sorted(self.overrides.items()))


def _parse_value(text: str, default: Any) -> Any:
    if isinstance(default, bool):
        lowered = text.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected a boolean, got {text!r}")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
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
        try:
            overrides[key] = _parse_value(text.strip(), defaults[key])
        except ValueError as exc:
            raise MethodParameterError(f"{spec!r}: {key}: {exc}") from None
    params = resolve_parameters(method_cls, overrides)
    return MethodVariant(name=name, params=params, overrides=overrides)
