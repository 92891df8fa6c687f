"""The method interface: what a method is (built-in or plugin), its declared parameters and
what it declares about itself.

The contract for a method is :class:`MethodProtocol` (a structural ``typing.Protocol``):
a ``name``, a ``parameters`` mapping of declared parameters with defaults, a constructor
taking those parameters as keyword arguments, and ``solve(problem) -> Result``.
:class:`Method` and :func:`ikbench.methods.framework.driver.iterate` make that easy but are
not required. The contract's version is :data:`PLUGIN_API_VERSION` (``CHANGELOG.md`` lists
what changed between versions).

Optionally, a method declares:

* ``distributions``: the installed distributions (as pip spells them) whose code produces
  its rows, e.g. ``("pin-pink", "qpsolvers")``, or a class method
  ``distributions_for(params) -> tuple[str, ...]`` when they depend on the parameters (the
  QP solver a ``solver`` parameter selects). The harness records their versions with every
  row, beside those every row depends on, and adds the distribution that ships the method's
  own module when :func:`importlib.metadata.packages_distributions` knows it
  (:func:`method_distributions`);
* ``capabilities``: the problems it can take
  (:class:`ikbench.methods.framework.capabilities.Capabilities`);
* ``info``: a :class:`MethodInfo`, everything else the harness needs to know about it: its
  role, the suites it runs on by default (and with which variants), its figure style, whether
  it runs compiled kernels that need a warm-up, its speed goal and the threads a solve
  runs. Without it a method has the defaults of :class:`MethodInfo` (no default suite: it
  runs where ``--method`` names it; one thread);
* ``threads_for(params) -> int``: a class method, when its threads depend on the
  parameters (optik's ``parallelism``); else ``info.threads`` (:func:`method_threads`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata
from typing import Any, ClassVar, Protocol, runtime_checkable

from ikbench.problems import Problem, Result
from ikbench.problems.exceptions import IkBenchError

# The version of the method interface a plugin is written against: the major number changes
# when a plugin written for the previous one may stop working, the minor one when something
# is added (or a previous form still works, with a DeprecationWarning). CHANGELOG.md.
PLUGIN_API_VERSION = "2.0"
# ``MethodInfo.suites`` key for every suite that has no entry of its own.
EVERY_SUITE = "*"
# Roles a method plays in the comparison (descriptive; listings and run.json show them).
ROLES = ("proposed", "paper", "baseline", "peer", "other")


class MethodParameterError(IkBenchError, ValueError):
    """A method was given an unknown parameter or a value of the wrong kind."""


@dataclass(frozen=True)
class FigureStyle:
    """How a method's default variant is drawn in every figure of a report (its other
    variants get shades of the colour and other line styles).

    Attributes:
        color: A matplotlib colour, e.g. ``"#D55E00"``.
        marker: A matplotlib marker, e.g. ``"o"``.
        linestyle: A matplotlib line style: ``"-"``, ``"--"``, ``"-."``, ``":"`` or a dash
            tuple ``(offset, (on, off, ...))`` in points.
    """

    color: str
    marker: str = "o"
    linestyle: str | tuple = "-"

    def as_json(self) -> dict[str, Any]:
        """The style as run.json stores it (``{"color", "marker", "linestyle"}``)."""
        return {"color": self.color, "marker": self.marker, "linestyle": self.linestyle}


QP_KINDS = (None, "native", "python")  # MethodInfo.qp


@dataclass(frozen=True)
class MethodInfo:
    """What a method declares about itself, beyond its parameters (the ``info`` class
    attribute of a method; every field is optional).

    Attributes:
        role: What it is in the comparison, one of :data:`ROLES`: ``proposed`` (the paper's
            method), ``paper`` (the paper's other methods), ``baseline`` (prioritized IK
            from the literature), ``peer`` (IK solvers practitioners use), ``other``.
        rank: Where it stands in listings and among a suite's default methods (smaller
            first; the built-ins use 10, 20, ...); unranked methods follow, in the order
            they were registered.
        suites: The suites it runs on when the user names no ``--method``: suite name ->
            its variant specs there (an empty tuple: the method with its defaults); the key
            :data:`EVERY_SUITE` stands for every suite without an entry of its own. A
            sequence of suite names is short for ``{suite: ()}`` each.
        style: Its figure style (None: the report gives it the next free one).
        compiled: Whether it runs compiled (numba) kernels, loaded by a warm-up before any
            timed solve (:mod:`ikbench.methods.framework.warmup`).
        speed_goal: Its time per iteration goal as a multiple of the Pinocchio floor (the
            forward kinematics and Jacobians every method pays per iteration), dimensionless;
            None: no goal.
        threads: The threads one solve keeps busy (TRAC-IK: 2, its two solvers racing
            against a wall-clock budget); the harness runs the jobs of a method with more
            than one in a phase of their own, with at most ``cores // threads`` workers,
            so that each solve gets the cores it is designed for.
        qp: Whether it is QP-based IK, and where its QP is built and solved each iteration:
            ``"native"`` (compiled code, e.g. roboplan's OInK), ``"python"`` (assembled in a
            Python loop, e.g. mink), None (not QP-based). With ``capabilities.priorities``
            it picks the opponent of the verdict's line on the proposed method against the
            fastest native QP-based method with strict priorities.
        imports: Modules its solves import that take long to import (the Robotics
            Toolbox: 0.5-1.4 s), by dotted name. A run imports them in its process before
            it forks the worker processes, which inherit them instead of each importing
            them again at its first solve and after every restart
            (:func:`ikbench.methods.framework.warmup.preload_imports`).
    """

    role: str = "other"
    rank: float = math.inf
    suites: Mapping[str, tuple[str, ...]] | Sequence[str] = field(default_factory=dict)
    style: FigureStyle | None = None
    compiled: bool = False
    speed_goal: float | None = None
    threads: int = 1
    qp: str | None = None
    imports: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise MethodParameterError(f"role {self.role!r} is not one of {', '.join(ROLES)}")
        if isinstance(self.suites, str):
            raise MethodParameterError(f"suites: a sequence of names, not the str {self.suites!r}")
        suites = self.suites
        if not isinstance(suites, Mapping):
            suites = dict.fromkeys(suites, ())
        specs = {str(suite): tuple(variants) for suite, variants in suites.items()}
        object.__setattr__(self, "suites", specs)
        if self.speed_goal is not None and not self.speed_goal > 0:
            raise MethodParameterError(f"speed_goal must be positive, got {self.speed_goal!r}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1:
            raise MethodParameterError(f"threads must be an int >= 1, got {self.threads!r}")
        if self.qp not in QP_KINDS:
            raise MethodParameterError(f"qp must be one of {QP_KINDS}, got {self.qp!r}")
        object.__setattr__(self, "imports", _module_names(self.imports))

    @property
    def suite_specs(self) -> Mapping[str, tuple[str, ...]]:
        """:attr:`suites` as a mapping, suite name -> variant specs (``()``: the defaults)."""
        if isinstance(self.suites, Mapping):
            return self.suites
        return dict.fromkeys(self.suites, ())

    def default_specs(self, suite: str, name: str) -> tuple[str, ...]:
        """The variant specs of method ``name`` on ``suite`` when the user names none."""
        suites = self.suite_specs
        if suite in suites:
            specs = suites[suite]
        elif EVERY_SUITE in suites:
            specs = suites[EVERY_SUITE]
        else:
            return ()
        return specs or (name,)


def _module_names(imports: object) -> tuple[str, ...]:
    """``imports`` as a tuple of dotted module names (:attr:`MethodInfo.imports`)."""
    if isinstance(imports, str) or not isinstance(imports, Sequence):
        raise MethodParameterError(
            f"imports: a sequence of module names, not the {type(imports).__name__} {imports!r}"
        )
    for name in imports:
        if not isinstance(name, str) or not all(part.isidentifier() for part in name.split(".")):
            raise MethodParameterError(f"imports: {name!r} is not a dotted module name")
    return tuple(imports)


DEFAULT_INFO = MethodInfo()


def method_info(method_cls: Any) -> MethodInfo:
    """The :class:`MethodInfo` a method class declares (``info``), else the defaults."""
    info = getattr(method_cls, "info", None)
    return info if isinstance(info, MethodInfo) else DEFAULT_INFO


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
        sentinels: Words a numeric parameter takes besides numbers (e.g. ``"problem"``:
            derived from the problem). A parameter with a numeric range whose default is a
            word takes that word or a number in the range.
    """

    default: Any
    description: str = ""
    choices: tuple[Any, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    sentinels: tuple[str, ...] = ()

    def words(self) -> tuple[str, ...]:
        """The words a numeric parameter takes besides numbers (none: not numeric)."""
        numeric = isinstance(self.default, int | float) and not isinstance(self.default, bool)
        ranged = self.minimum is not None or self.maximum is not None
        if isinstance(self.default, str) and ranged:
            return (self.default, *self.sentinels)
        return self.sentinels if numeric or ranged else ()

    def check(self, method: str, key: str, value: Any) -> None:
        """Raise :class:`MethodParameterError` naming ``key`` if ``value`` is not allowed."""
        if self.choices is not None and value not in self.choices:
            raise MethodParameterError(
                f"method {method!r}: {key}={value!r} is not one of {self.choices}"
            )
        numeric = isinstance(self.default, int | float) and not isinstance(self.default, bool)
        if self.choices is None and isinstance(value, str) and (numeric or self.words()):
            if value not in self.words():
                allowed = " or ".join(repr(w) for w in self.words())
                raise MethodParameterError(
                    f"method {method!r}: {key}={value!r} is not a number"
                    + (f" (nor {allowed})" if allowed else "")
                )
            return
        if not isinstance(value, int | float) or isinstance(value, bool):
            return
        low, high = self.minimum, self.maximum
        too_low = low is not None and (value <= low if self.exclusive_minimum else value < low)
        if not math.isfinite(value) or too_low or (high is not None and value > high):
            lower = "(-inf" if low is None else f"{'(' if self.exclusive_minimum else '['}{low}"
            interval = f"{lower}, {'inf)' if high is None else f'{high}]'}"
            finite = "a finite number " if not math.isfinite(value) else ""
            message = f"method {method!r}: {key}={value!r} is not {finite}in {interval}"
            raise MethodParameterError(message)


@runtime_checkable
class MethodProtocol(Protocol):
    """What the harness needs from a method (``distributions``, ``distributions_for``,
    ``capabilities`` and ``info`` are optional: see the module docstring)."""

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


def method_threads(method_cls: Any, params: Mapping[str, Any]) -> int:
    """The threads one solve of ``method_cls`` with ``params`` keeps busy: its class method
    ``threads_for(params)`` when it has one, else ``info.threads`` (default 1).

    Raises:
        MethodParameterError: ``threads_for`` gave no int >= 1.
    """
    hook = getattr(method_cls, "threads_for", None)
    threads = hook(params) if callable(hook) else method_info(method_cls).threads
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        name = getattr(method_cls, "name", method_cls)
        raise MethodParameterError(f"method {name!r}: threads must be an int >= 1, got {threads!r}")
    return threads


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
    code produces their rows, and ``info`` to what else they declare (:class:`MethodInfo`).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    parameters: ClassVar[Mapping[str, Parameter]] = {}
    distributions: ClassVar[tuple[str, ...]] = ()
    info: ClassVar[MethodInfo] = DEFAULT_INFO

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
