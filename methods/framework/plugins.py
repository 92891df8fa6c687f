"""Methods written outside this repository: where plugin modules come from.

A plugin adds methods without editing ikbench, in one of two ways:

* an installed distribution declares entry points in the group ``ikbench.methods``; each
  entry point loads a method class (or a module, whose methods are discovered as below);
* a module named on the command line (``ikbench run --plugin MODULE``, ``pytest
  --ikbench-plugin MODULE``) or in the environment variable ``IKBENCH_PLUGINS``
  (``os.pathsep``-separated): an importable dotted name or the path of a ``.py`` file.

A plugin module goes through the same discovery as the built-in method modules
(:func:`ikbench.methods.framework.registry.register_module_methods`): it exposes its methods
either explicitly, as a sequence ``IKBENCH_METHODS`` of classes, or implicitly: every class
*defined in the module* that has ``name``, ``parameters`` and ``solve`` is a method. The only
contract is the method interface of :mod:`ikbench.methods.framework.interface` (a ``name``,
a ``parameters`` mapping with defaults, a constructor taking those parameters as keyword
arguments, ``solve(problem) -> Result``; optionally ``info``, ``distributions`` and
``capabilities``), version :data:`ikbench.PLUGIN_API_VERSION`; the
:class:`ikbench.methods.Method` base class is optional.

Every failure (the module does not import, a class breaks the interface, a name already
exists) raises :class:`PluginError` with a message that names the plugin.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from ikbench.methods.framework.registry import (
    EXPLICIT_LIST,
    PluginError,
    check_method_class,
    methods_in_module,
    register_classes,
    register_module_methods,
)

ENTRY_POINT_GROUP = "ikbench.methods"
ENV_VAR = "IKBENCH_PLUGINS"

_file_modules: dict[Path, ModuleType] = {}

__all__ = (
    "ENTRY_POINT_GROUP",
    "ENV_VAR",
    "EXPLICIT_LIST",
    "PluginError",
    "check_method_class",
    "import_plugin_module",
    "load_entry_point_plugins",
    "load_module_plugin",
    "load_plugins",
    "methods_in_module",
    "plugins_from_environment",
    "register_plugin_methods",
)


def register_plugin_methods(classes: Sequence[Any], origin: str) -> list[str]:
    """Check each class against the interface and register it; returns the method names."""
    return register_classes(classes, origin)


# Top-level packages of the plugin API 1.0, which moved into the ``ikbench`` namespace in 2.0.
_OLD_PACKAGES = frozenset({"methods", "problems", "bench"})


def _import_failure(origin: str, exc: BaseException) -> PluginError:
    message = f"plugin {origin} failed to import: {type(exc).__name__}: {exc}"
    missing = getattr(exc, "name", None) if isinstance(exc, ModuleNotFoundError) else None
    if missing and missing.split(".")[0] in _OLD_PACKAGES:
        top = missing.split(".")[0]
        message += (
            f"; the package {top!r} is 'ikbench.{top}' since plugin API 2.0: write "
            f"'from ikbench.{top} import ...' (or 'from ikbench import ...'; CHANGELOG.md)"
        )
    return PluginError(message)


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
    return register_module_methods(module, origin)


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
        PluginError: A plugin fails to import, breaks the method interface or reuses a name.
    """
    names = load_entry_point_plugins() if entry_points else []
    specs = [*(plugins_from_environment() if environment else []), *modules]
    for spec in dict.fromkeys(specs):
        names += load_module_plugin(spec)
    return list(dict.fromkeys(names))
