"""The chain from a robot's root to one frame as a URDF *file* generated from the Pinocchio
model, for the libraries that load a robot from a path only (pybullet's ``loadURDF``,
optik's ``Robot.from_urdf_file``).

The file is :func:`~ikbench.methods.adapters.serial_chain.generated_urdf`'s: the chain's
joints alone (a whole-robot URDF such as g1's would give the library every other joint
too, and pybullet wants a start value for each), their placements and axes as the model
has them, lengths in metres, the Pinocchio model's limits, no visual, collision or inertial
element (nothing to resolve, and a link frame that is its centre-of-mass frame).

The file is named by its content's hash in ``chains`` of ikbench's cache
(``$IKBENCH_CACHE``, by default the user cache directory), written once (atomically:
processes that write the same chain at once write the same bytes) and then reused by every
process and run: one file per distinct chain, never a directory left behind. (A temporary
directory per process leaked one directory per worker: a worker process ends without
running ``atexit``.) Where the cache cannot be written, the file goes to a temporary
directory of this process, removed when it ends.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import re
import shutil
import tempfile
import threading
import weakref
from dataclasses import dataclass
from pathlib import Path

from ikbench.methods.adapters.serial_chain import (
    SerialChain,
    generated_urdf,
    path_joints,
    serial_chain,
)
from ikbench.problems import Robot
from ikbench.problems.reference_cache import cache_root


@dataclass(frozen=True)
class ChainFile:
    """A chain's generated URDF on disk.

    Attributes:
        chain: The chain (joint indices in the robot's q, Pinocchio's limits).
        path: The URDF file, metres.
        base_link: Its root link (the robot's world frame).
        tip_link: The link of the chain's frame.
        joint_names: The chain's joints in that file, root to tip.
    """

    chain: SerialChain
    path: Path
    base_link: str
    tip_link: str
    joint_names: tuple[str, ...]


_FALLBACK: list[Path] = []  # this process's temporary directory (cache not writable)
_FILES: weakref.WeakKeyDictionary[Robot, dict[str, ChainFile]] = weakref.WeakKeyDictionary()
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")  # characters kept out of a file name


def chains_directory() -> Path:
    """Where chain files are kept: ``chains`` of ``$IKBENCH_CACHE`` or of the user cache."""
    return cache_root() / "chains"


def _remove(path: Path, owner: int) -> None:
    if os.getpid() == owner:  # not from a forked worker: the parent may still use it
        shutil.rmtree(path, ignore_errors=True)


def _fallback_directory() -> Path:
    if not _FALLBACK:
        path = Path(tempfile.mkdtemp(prefix="ikbench-chains-"))
        atexit.register(_remove, path, os.getpid())
        _FALLBACK.append(path)
    return _FALLBACK[0]


def _file_name(robot: Robot, frame: str, text: str) -> str:
    """``<robot>-<frame>-<hash of the text>.urdf``, the names made safe for a file name."""
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]
    return f"{_UNSAFE.sub('_', robot.name)}-{_UNSAFE.sub('_', frame)}-{digest}.urdf"


def _holds(path: Path, text: str) -> bool:
    try:
        return path.read_text(encoding="utf-8") == text
    except (OSError, UnicodeDecodeError):
        return False


def _write_once(directory: Path, name: str, text: str) -> Path:
    """``directory / name`` holding ``text``: kept if it holds it already, else written to a
    file of this process and thread and renamed into place (never half a file). Raises
    OSError when the directory cannot be written."""
    path = directory / name
    if _holds(path, text):
        return path
    directory.mkdir(parents=True, exist_ok=True)
    partial = directory / f".{name}.{os.getpid()}.{threading.get_ident()}.tmp"
    try:
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def _written(robot: Robot, frame: str, text: str) -> Path:
    """The file holding ``text``, in the cache or, where it cannot be written, in this
    process's temporary directory."""
    name = _file_name(robot, frame, text)
    try:
        return _write_once(chains_directory(), name, text)
    except OSError:
        return _write_once(_fallback_directory(), name, text)


def chain_file(robot: Robot, frame: str) -> ChainFile:
    """The generated URDF file of ``robot``'s chain to ``frame`` (made once per Robot object
    and frame, and again if the file has gone since: a cleared cache)."""
    per_robot = _FILES.setdefault(robot, {})
    known = per_robot.get(frame)
    if known is None or not known.path.is_file():
        chain = serial_chain(robot, frame)
        text, base, tip = generated_urdf(robot, frame)
        path = _written(robot, frame, text)
        names = tuple(robot.model.names[j] for j in path_joints(robot, frame))
        per_robot[frame] = ChainFile(chain, path, base, tip, names)
    return per_robot[frame]
