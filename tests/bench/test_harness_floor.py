"""``tools/harness_floor.py``: the harness per solve of one solver group under each
condition it names, each a positive figure from the groups it measured."""

from __future__ import annotations

import re
import subprocess
import sys

from _paths import REPO


def test_harness_floor_prints_every_condition_with_a_measured_figure() -> None:
    done = subprocess.run(
        [sys.executable, str(REPO / "tools" / "harness_floor.py"), "--groups", "1",
         "--other", "dls_nullspace"],
        capture_output=True, text=True, timeout=600, check=True,
    )  # fmt: skip
    lines = done.stdout.strip().splitlines()
    assert lines[0].startswith("spring_zeta on panda pose")
    figures = {}
    for line in lines[1:]:
        match = re.fullmatch(
            r"\s+(.+?)\s+median\s+([\d.]+) us \(range ([\d.]+)-([\d.]+), 1 group\)", line
        )
        assert match, line
        name, median, low, high = match.groups()
        figures[name] = float(median)
        assert 0 < float(low) <= float(median) <= float(high)
    assert list(figures) == [
        "warm",
        "dls_nullspace between",
        "new problems",
        "new problems, dls_nullspace between",
        "problems judged by dls_nullspace before",
    ]


def test_harness_floor_refuses_bad_arguments_naming_them() -> None:
    tool = str(REPO / "tools" / "harness_floor.py")
    for arguments, named in (
        (["--groups", "0"], "--groups must be >= 1, got 0"),
        (["--method", "nosuch"], "unknown method 'nosuch'"),
        (["--robot", "nosuch", "--groups", "1"], "--robot: unknown robot 'nosuch'"),
    ):
        done = subprocess.run(
            [sys.executable, tool, *arguments], capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 2, done.stderr
        assert named in done.stderr and "Traceback" not in done.stderr
