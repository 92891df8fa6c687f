"""URDF files of the installed ``example-robot-data`` package (metres, kinematics only).

Files are located through the installed distribution's file list
(:func:`importlib.metadata.files`), never through an absolute path, and nothing is
downloaded.
"""

from __future__ import annotations

from functools import cache
from importlib import metadata
from pathlib import Path

from ikbench.problems.exceptions import IkBenchError

DISTRIBUTION = "example-robot-data"
_PACKAGE_XML = "share/example-robot-data/package.xml"


class RobotDataNotFoundError(IkBenchError, FileNotFoundError):
    """The ``example-robot-data`` distribution or one of its URDF files is not installed."""


@cache
def example_robot_data_dir() -> Path:
    """The ``robots`` directory of the installed example-robot-data distribution."""
    try:
        files = metadata.files(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        raise RobotDataNotFoundError(f"the {DISTRIBUTION!r} package is not installed") from None
    for file in files:
        if file.as_posix().endswith(_PACKAGE_XML):
            return Path(str(file.locate())).parent / "robots"
    raise RobotDataNotFoundError(f"{DISTRIBUTION!r} is installed but has no {_PACKAGE_XML}")


def example_robot_urdf(relative: str) -> Path:
    """Absolute path of ``relative`` (e.g. ``ur_description/urdf/ur5_robot.urdf``)."""
    path = example_robot_data_dir() / relative
    if not path.is_file():
        raise RobotDataNotFoundError(f"{DISTRIBUTION} has no file {relative!r} ({path})")
    return path
