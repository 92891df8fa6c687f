"""Run metadata: when, where and with what a run was made."""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from ikbench.bench.report.run_json_keys import METHOD_KINDS, METHOD_STYLES
from ikbench.methods import PLUGIN_API_VERSION, method_info, registered_methods
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.foreign_env import foreign_version


def _version(name: str) -> str:
    foreign = foreign_version(name)  # "<env>-env:<dist>": a method's own environment's
    if foreign is not None:
        return foreign
    return _installed_version(name)


@cache
def _installed_version(name: str) -> str:
    """The installed version of distribution ``name``, looked up once per process (each
    lookup scans the installed distributions)."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


# What every row depends on, whatever the method: ikbench itself, the robot models and
# their kinematics, and the common evaluator's compiled kernels and reference optimizer.
HARNESS_DISTRIBUTIONS = ("ikbench", "pin", "numpy", "scipy", "numba", "example-robot-data")
PYTHON = "python"


@cache
def environment(distributions: tuple[str, ...] = ()) -> dict[str, str]:
    """``{name: version}`` of the harness's distributions, then ``distributions`` (a
    method's), then Python; a distribution that is not installed says so."""
    names = dict.fromkeys((*HARNESS_DISTRIBUTIONS, *distributions))
    versions = {name: _version(name) for name in names if name != PYTHON}
    return {**versions, PYTHON: platform.python_version()}


def merged_versions(environments: Mapping[str, Mapping[str, str]]) -> dict[str, str]:
    """Every library of ``environments`` with its version, sorted by name; a library found
    at several versions (a run resumed after an upgrade) lists them, ``', '``-joined."""
    found: dict[str, set[str]] = {}
    for versions in environments.values():
        for name, version in versions.items():
            found.setdefault(name, set()).add(version)
    return {name: ", ".join(sorted(found[name])) for name in sorted(found)}


def cpu_model() -> str:
    """The CPU model name, from /proc/cpuinfo where available."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# In a source checkout this module is <repository>/bench/run/metadata.py and the package's
# own __init__ is <repository>/ikbench/__init__.py; an installed copy has no repository.
SOURCE_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(SOURCE_ROOT), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def git_commit() -> str:
    """ikbench's own commit when it runs from a source checkout (``+dirty`` with uncommitted
    changes to tracked files outside ``reports/``, which holds generated output), else
    ``not a source checkout``: never the commit of the directory it is run from."""
    top = _git("rev-parse", "--show-toplevel")
    own = (SOURCE_ROOT / "ikbench" / "__init__.py").is_file()
    if not top or not own or Path(top).resolve() != SOURCE_ROOT:
        return "not a source checkout"
    commit = _git("rev-parse", "--short", "HEAD") or "unknown"
    changed = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!reports")
    return commit + ("+dirty" if changed else "")


def machine_description() -> str:
    """CPU model, core count and platform, e.g. ``AMD EPYC, 2 cores, Linux x86_64``."""
    return f"{cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}"


def provenance(environments: Mapping[str, Mapping[str, str]]) -> dict[str, Any]:
    """run.json's ``versions`` (every library that produced a row, name -> version) and
    ``environments`` (each ``env_id`` of the rows -> its ``{name: version}``)."""
    return {
        "versions": merged_versions(environments),
        "environments": {key: dict(sorted(env.items())) for key, env in environments.items()},
    }


def declared_styles() -> dict[str, dict[str, Any]]:
    """``{method: {"color", "marker", "linestyle"}}`` of every registered method (built-in or
    plugin) that declares a figure style (``MethodInfo.style``), in registry order. All of
    them, not only the run's: the report gives the other methods colours none of these use."""
    infos = {name: method_info(cls) for name, cls in registered_methods().items()}
    return {name: info.style.as_json() for name, info in infos.items() if info.style}


def declared_kinds() -> dict[str, dict[str, Any]]:
    """``{method: {"role", "qp", "priorities"}}`` of every registered method: its declared
    role (``MethodInfo.role``), whether it is QP-based and where its QP runs
    (``MethodInfo.qp``: ``native``, ``python`` or None) and its priorities
    (``capabilities.priorities``: ``strict`` or ``weighted``)."""
    kinds = {}
    for name, cls in registered_methods().items():
        info = method_info(cls)
        kinds[name] = {
            "role": info.role,
            "qp": info.qp,
            "priorities": capabilities_of(cls).priorities,
        }
    return kinds


def run_metadata(
    environments: Mapping[str, Mapping[str, str]] | None = None, **extra: Any
) -> dict[str, Any]:
    """Date, command line, commit, machine, the plugin API version, the library versions of
    the rows' ``environments`` (:func:`provenance`) and the methods' figure styles
    (:func:`declared_styles`) and kinds (:func:`declared_kinds`)."""
    return {
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": " ".join(["ikbench", *sys.argv[1:]]),
        "ikbench_version": _version("ikbench"),
        "plugin_api_version": PLUGIN_API_VERSION,
        "commit": git_commit(),
        "machine": machine_description(),
        "python": platform.python_version(),
        **provenance(environments or {}),
        METHOD_STYLES: declared_styles(),
        METHOD_KINDS: declared_kinds(),
        **extra,
    }


def write_metadata(out_dir: Path, metadata: dict[str, Any]) -> Path:
    """Write ``run.json`` into ``out_dir``."""
    path = out_dir / "run.json"
    path.write_text(json.dumps(metadata, indent=2, default=str) + "\n")
    return path
