"""Run metadata: when, where and with what a run was made."""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import subprocess
import sys
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


@cache
def library_versions() -> str:
    """``name=version`` of the libraries that determine the numbers, ';'-joined."""
    names = ("ikbench", "pin", "numpy", "scipy", "mujoco", "mink", "qpsolvers", "daqp")
    parts = []
    for name in names:
        try:
            parts.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            continue
    parts.append(f"python={platform.python_version()}")
    return ";".join(parts)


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


def run_metadata(**extra: Any) -> dict[str, Any]:
    """Date, command line, commit, machine and library versions of this process."""
    return {
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": " ".join(["ikbench", *sys.argv[1:]]),
        "ikbench_version": _version("ikbench"),
        "commit": git_commit(),
        "machine": machine_description(),
        "python": platform.python_version(),
        "versions": library_versions(),
        **extra,
    }


def write_metadata(out_dir: Path, metadata: dict[str, Any]) -> Path:
    """Write ``run.json`` into ``out_dir``."""
    path = out_dir / "run.json"
    path.write_text(json.dumps(metadata, indent=2, default=str) + "\n")
    return path
