"""The directories tests name, wherever their file sits under ``tests/``: the tests' root
(helper modules and test plugins, put on a subprocess's ``PYTHONPATH``) and the repository."""

from __future__ import annotations

from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parent
REPO = TESTS_DIR.parent
