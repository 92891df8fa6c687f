"""Methods written outside this repository: discovery, loading and protocol checks.

A plugin adds methods without editing ikbench, in one of two ways:

* an installed distribution declares entry points in the group ``ikbench.methods``; each
  entry point loads a method class (or a module, whose methods are discovered as below);
* a module named on the command line (``ikbench run --plugin MODULE``, ``pytest
  --ikbench-plugin MODULE``) or in the environment variable ``IKBENCH_PLUGINS``
  (``os.pathsep``-separated): an importable dotted name or the path of a ``.py`` file.

A plugin module exposes its methods either explicitly, as a sequence ``IKBENCH_METHODS`` of
classes, or implicitly: every class *defined in the module* that has ``name``,
``parameters`` and ``solve`` is a method. The only contract is the method protocol of
:mod:`ikbench.methods.framework.protocol` (a ``name``, a ``parameters`` mapping with
defaults, a constructor taking those parameters as keyword arguments,
``solve(problem) -> Result``); the
:class:`ikbench.methods.Method` base class is optional.

Every failure (the module does not import, a class breaks the protocol, a name already
exists) raises :class:`PluginError` with a message that names the plugin.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from ikbench.methods.framework.protocol import declared_defaults
from ikbench.methods.framework.registry import method_origin, register_method, registered_methods
from ikbench.problems.exceptions import IkBenchError

ENTRY_POINT_GROUP = "ikbench.methods"
ENV_VAR = "IKBENCH_PLUGINS"
EXPLICIT_LIST = "IKBENCH_METHODS"
_FORBIDDEN_IN_NAMES = frozenset(":,=; \t\n")

_file_modules: dict[Path, ModuleType] = {}


class PluginError(IkBenchError):
    """A plugin could not be loaded; the message names the plugin."""


def check_method_class(obj: Any, origin: str) -> None:
    """Refuse ``obj`` unless it follows the method protocol.

    Args:
        obj: The candidate method class.
        origin: The plugin it came from, for the message.

    Raises:
        PluginError: ``obj`` is not a class, has no usable ``name``, no ``parameters``
            mapping, no callable ``solve``, or a constructor that does not take its declared
            parameters as keyword arguments.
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
    """The method classes a plugin module exposes (``IKBENCH_METHODS`` or discovery)."""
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


def register_plugin_methods(classes: Sequence[Any], origin: str) -> list[str]:
    """Check each class against the protocol and register it; returns the method names."""
    for cls in classes:
        check_method_class(cls, origin)
    names = []
    for cls in classes:
        name = cls.name
        known = registered_methods()
        if name in known and known[name] is not cls:
            other = method_origin(name)
            raise PluginError(
                f"plugin {origin}: method name {name!r} already exists "
                f"({'plugin ' + other if other else 'built-in method'}"
                f" {getattr(known[name], '__module__', '?')}.{known[name].__qualname__})"
            )
        register_method(cls, origin=origin)
        names.append(name)
    return names


def _import_failure(origin: str, exc: BaseException) -> PluginError:
    return PluginError(f"plugin {origin} failed to import: {type(exc).__name__}: {exc}")


def _file_module_name(path: Path) -> str:
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"ikbench_plugin_{stem}_{digest}"


def import_plugin_module(spec: str) -> tuple[ModuleType, str]:
    """Import a plugin module from a dotted name or a ``.py`` path; returns (module, origin)."""
    path = Path(spec).expanduser()
    is_path = spec.endswith(".py") or os.sep in spec or (os.altsep or os.sep) in spec
    if not is_path:
        origin = f"module {spec!r}"
        try:
            return importlib.import_module(spec), origin
        except Exception as exc:
            raise _import_failure(origin, exc) from exc
    path = path.resolve()
    origin = f"file {str(path)!r}"
    if path in _file_modules:
        return _file_modules[path], origin
    if not path.is_file():
        raise PluginError(f"plugin {origin} failed to import: no such file")
    name = _file_module_name(path)
    module_spec = importlib.util.spec_from_file_location(name, path)
    if module_spec is None or module_spec.loader is None:
        raise PluginError(f"plugin {origin} failed to import: not a Python module")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # so that method classes pickle by reference
    try:
        module_spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise _import_failure(origin, exc) from exc
    _file_modules[path] = module
    return module, origin


def load_module_plugin(spec: str) -> list[str]:
    """Load the methods of one plugin module (dotted name or ``.py`` path)."""
    module, origin = import_plugin_module(spec)
    return register_plugin_methods(methods_in_module(module, origin), origin)


def _entry_point_origin(entry_point: metadata.EntryPoint) -> str:
    dist = getattr(entry_point, "dist", None)
    owner = f" of {dist.name} {dist.version}" if dist is not None else ""
    return f"entry point '{entry_point.name} = {entry_point.value}'{owner}"


def load_entry_point_plugins(group: str = ENTRY_POINT_GROUP) -> list[str]:
    """Load every installed entry point of ``group`` (a method class or a plugin module)."""
    names: list[str] = []
    for entry_point in metadata.entry_points(group=group):
        origin = _entry_point_origin(entry_point)
        try:
            obj = entry_point.load()
        except Exception as exc:
            raise _import_failure(origin, exc) from exc
        classes = methods_in_module(obj, origin) if inspect.ismodule(obj) else [obj]
        names += register_plugin_methods(classes, origin)
    return names


def plugins_from_environment(environ: Mapping[str, str] | None = None) -> list[str]:
    """Plugin specs listed in ``IKBENCH_PLUGINS`` (``os.pathsep``-separated)."""
    value = (os.environ if environ is None else environ).get(ENV_VAR, "")
    return [part.strip() for part in value.split(os.pathsep) if part.strip()]


def load_plugins(
    modules: Sequence[str] = (),
    *,
    entry_points: bool = True,
    environment: bool = True,
) -> list[str]:
    """Load installed entry points, ``IKBENCH_PLUGINS`` and ``modules``; idempotent.

    Args:
        modules: Plugin module specs (dotted names or ``.py`` paths), e.g. from ``--plugin``.
        entry_points: Also load the entry points of the group ``ikbench.methods``.
        environment: Also load the modules listed in ``IKBENCH_PLUGINS``.

    Returns:
        The names of the methods the plugins provide, in loading order.

    Raises:
        PluginError: A plugin fails to import, breaks the protocol or reuses a name.
    """
    names = load_entry_point_plugins() if entry_points else []
    specs = [*(plugins_from_environment() if environment else []), *modules]
    for spec in dict.fromkeys(specs):
        names += load_module_plugin(spec)
    return list(dict.fromkeys(names))
