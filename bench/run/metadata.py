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


def git_commit() -> str:
    """The current commit of the working directory's repository, or ``unknown``."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def machine_description() -> str:
    """CPU model, core count and platform, e.g. ``AMD EPYC, 2 cores, Linux x86_64``."""
    return f"{cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}"


def run_metadata(**extra: Any) -> dict[str, Any]:
    """Date, command line, commit, machine and library versions of this process."""
    return {
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": " ".join(["ikbench", *sys.argv[1:]]),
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
