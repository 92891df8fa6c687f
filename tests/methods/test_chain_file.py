"""The generated chain files pybullet and optik load: kept once per content in ikbench's
cache, never a directory left behind by a process that ends without ``atexit`` (a worker)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ikbench.methods.adapters.chain_file import chain_file, chains_directory
from ikbench.methods.adapters.serial_chain import generated_urdf
from ikbench.problems import ROBOTS

FRAME = "tool0"


def _fresh_ur5():
    """A Robot object of its own (``get_robot``'s is shared, with its files already made)."""
    return ROBOTS["ur5"].build()


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_the_file_is_in_the_cache_and_holds_the_generated_urdf(cache: Path) -> None:
    robot = _fresh_ur5()
    made = chain_file(robot, FRAME)
    assert made.path.parent == chains_directory() == cache / "chains"
    assert made.path.read_text(encoding="utf-8") == generated_urdf(robot, FRAME)[0]


def test_robots_with_the_same_chain_share_one_file(cache: Path) -> None:
    first, second = chain_file(_fresh_ur5(), FRAME), chain_file(_fresh_ur5(), FRAME)
    assert first.path == second.path
    assert [p.name for p in (cache / "chains").iterdir()] == [first.path.name]


def test_a_file_gone_from_the_cache_is_made_again(cache: Path) -> None:
    robot = _fresh_ur5()
    path = chain_file(robot, FRAME).path
    path.unlink()
    again = chain_file(robot, FRAME)
    assert again.path.read_text(encoding="utf-8") == generated_urdf(robot, FRAME)[0]


def test_a_file_holding_something_else_is_replaced(cache: Path) -> None:
    robot = _fresh_ur5()
    path = chain_file(robot, FRAME).path
    path.write_text("<robot/>", encoding="utf-8")
    again = chain_file(_fresh_ur5(), FRAME)
    assert again.path.read_text(encoding="utf-8") == generated_urdf(robot, FRAME)[0]


def test_an_unwritable_cache_falls_back_to_a_temporary_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    not_a_directory = tmp_path / "a-file"
    not_a_directory.write_text("", encoding="utf-8")
    monkeypatch.setenv("IKBENCH_CACHE", str(not_a_directory))
    robot = _fresh_ur5()
    made = chain_file(robot, FRAME)
    assert not made.path.is_relative_to(not_a_directory)
    assert made.path.read_text(encoding="utf-8") == generated_urdf(robot, FRAME)[0]


def test_a_process_ending_without_atexit_leaves_no_directory(tmp_path: Path) -> None:
    """A multiprocessing worker ends with ``os._exit``: nothing may rely on ``atexit``."""
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    script = (
        "import os\n"
        "from ikbench.methods.adapters.chain_file import chain_file\n"
        "from ikbench.problems import get_robot\n"
        f"print(chain_file(get_robot('ur5'), {FRAME!r}).path)\n"
        "os._exit(0)\n"
    )
    environment = {**os.environ, "TMPDIR": str(temporary), "IKBENCH_CACHE": str(tmp_path / "c")}
    done = subprocess.run(
        [sys.executable, "-c", script], env=environment, capture_output=True, text=True, check=True
    )
    assert Path(done.stdout.strip()).is_file()
    assert list(temporary.iterdir()) == []
