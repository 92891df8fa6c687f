"""The method protocol and declared parameters.

The only contract for a method (built-in or plugin) is :class:`MethodProtocol`: a ``name``,
a ``parameters`` mapping of declared parameters with defaults, a constructor taking those
parameters as keyword arguments, and ``solve(problem) -> Result``. :class:`Method` and
:func:`ikbench.methods.framework.driver.iterate` make that easy but are not required.

Optionally, a method names the installed distributions (as pip spells them) whose code
produces its rows: ``distributions = ("pin-pink", "qpsolvers")``, or a class method
``distributions_for(params) -> tuple[str, ...]`` when they depend on the parameters (the
QP solver a ``solver`` parameter selects). The harness records their versions with every
row, beside those every row depends on, and adds the distribution that ships the method's
own module when :func:`importlib.metadata.packages_distributions` knows it
(:func:`method_distributions`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from typing import Any, ClassVar, Protocol, runtime_checkable

from ikbench.problems import Problem, Result
from ikbench.problems.exceptions import IkBenchError


class MethodParameterError(IkBenchError, ValueError):
    """A method was given an unknown parameter or a value of the wrong kind."""


@dataclass(frozen=True)
class Parameter:
    """A declared method parameter.

    Attributes:
        default: Default value; its type is the parameter's type.
        description: One line, with the unit where there is one.
        choices: Allowed values, if the parameter is categorical.
        minimum: Smallest allowed numeric value (a non-numeric value such as ``"problem"``
            is not range-checked).
        maximum: Largest allowed numeric value.
        exclusive_minimum: Whether ``minimum`` itself is excluded.
    """

    default: Any
    description: str = ""
    choices: tuple[Any, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False

    def check(self, method: str, key: str, value: Any) -> None:
        """Raise :class:`MethodParameterError` naming ``key`` if ``value`` is not allowed."""
        if self.choices is not None and value not in self.choices:
            raise MethodParameterError(
                f"method {method!r}: {key}={value!r} is not one of {self.choices}"
            )
        if not isinstance(value, int | float) or isinstance(value, bool):
            return
        low, high = self.minimum, self.maximum
        too_low = low is not None and (value <= low if self.exclusive_minimum else value < low)
        if not math.isfinite(value) or too_low or (high is not None and value > high):
            bound = "(" if self.exclusive_minimum else "["
            interval = (
                f"{bound}{'-inf' if low is None else low}, {'inf' if high is None else high}]"
            )
            raise MethodParameterError(f"method {method!r}: {key}={value!r} is not in {interval}")


@runtime_checkable
class MethodProtocol(Protocol):
    """What the harness needs from a method (``distributions`` and ``distributions_for``
    are optional: see the module docstring)."""

    name: str
    parameters: Mapping[str, Any]

    def solve(self, problem: Problem) -> Result: ...


@cache
def _packages_distributions() -> Mapping[str, list[str]]:
    return metadata.packages_distributions()


def shipping_distributions(method_cls: Any) -> tuple[str, ...]:
    """The installed distributions that ship the top-level package of ``method_cls``'s
    module (none for a module loaded from a file, or not installed)."""
    top = str(getattr(method_cls, "__module__", "") or "").split(".")[0]
    return tuple(_packages_distributions().get(top, ()))


def method_distributions(method_cls: Any, params: Mapping[str, Any]) -> tuple[str, ...]:
    """The distributions the rows of ``method_cls`` with ``params`` depend on: those it
    declares (``distributions_for(params)``, else ``distributions``, else none), then the
    ones that ship its module; each once, in that order."""
    hook = getattr(method_cls, "distributions_for", None)
    declared = hook(params) if callable(hook) else getattr(method_cls, "distributions", ())
    names = [*(declared or ()), *shipping_distributions(method_cls)]
    return tuple(dict.fromkeys(str(name) for name in names))


def declared_defaults(method_cls: Any) -> dict[str, Any]:
    """Defaults of a method's declared parameters (``Parameter`` objects or bare values)."""
    return {
        key: value.default if isinstance(value, Parameter) else value
        for key, value in dict(getattr(method_cls, "parameters", {}) or {}).items()
    }


def resolve_parameters(method_cls: Any, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Declared defaults updated with ``overrides``; unknown names, bad choices and
    out-of-range values raise :class:`MethodParameterError` naming the parameter."""
    params = declared_defaults(method_cls)
    unknown = sorted(set(overrides) - set(params))
    if unknown:
        raise MethodParameterError(
            f"method {method_cls.name!r} has no parameter {', '.join(unknown)}; "
            f"declared: {', '.join(params) or 'none'}"
        )
    params.update(overrides)
    for key, spec in dict(getattr(method_cls, "parameters", {}) or {}).items():
        if isinstance(spec, Parameter):
            spec.check(method_cls.name, key, params[key])
    return params


class Method:
    """Optional base class: stores resolved parameters in ``self.params``.

    Subclasses set ``name`` and ``parameters`` and implement :meth:`solve`; they set
    ``distributions`` (or override :meth:`distributions_for`) to the distributions whose
    code produces their rows.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    parameters: ClassVar[Mapping[str, Parameter]] = {}
    distributions: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **overrides: Any) -> None:
        self.params = resolve_parameters(type(self), overrides)

    @classmethod
    def distributions_for(cls, params: Mapping[str, Any]) -> tuple[str, ...]:
        """The distributions the rows of this method with ``params`` depend on; by default
        :attr:`distributions`."""
        return tuple(cls.distributions)

    def prepare(self, problem: Problem) -> None:
        """Work that depends on the robot, not on the query (a model conversion, loading
        compiled code), done before the timer starts; the harness calls it before every
        ``solve``, so it must be cheap when repeated (cache what it builds). Default: none.
        """

    def solve(self, problem: Problem) -> Result:  # pragma: no cover - interface
        raise NotImplementedError
