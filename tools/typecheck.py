"""Type-check ikbench as it is installed: ``ikbench.bench``, ``ikbench.methods``, ...

The source folders (``bench/``, ``methods/``, ``problems/``) install under other names
(``[tool.setuptools.package-dir]``), so mypy run on the folders would see ``bench.run`` where
the code imports ``ikbench.bench.run`` and lose every type across the boundary. This script
mirrors the installed layout with symbolic links under ``.mypy_cache/installed/`` (stable, so
mypy's cache stays warm) and checks the package ``ikbench`` there, with the settings of
``[tool.mypy]`` in ``pyproject.toml``.

Usage: ``python tools/typecheck.py`` (``make typecheck``); exit status as mypy's.
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

from mypy import api

ROOT = Path(__file__).resolve().parent.parent
TREE = ROOT / ".mypy_cache" / "installed"


def package_dir(root: Path) -> dict[str, str]:
    """``[tool.setuptools.package-dir]``: installed package name -> source folder."""
    config = tomllib.loads((root / "pyproject.toml").read_text())
    return dict(config["tool"]["setuptools"]["package-dir"])


def installed_layout(root: Path, tree: Path) -> None:
    """Links ``tree/ikbench/<name>`` to the source folder of each package in ``package-dir``."""
    package = tree / "ikbench"
    package.mkdir(parents=True, exist_ok=True)
    links = {package / "__init__.py": root / "ikbench" / "__init__.py"}
    for name, folder in package_dir(root).items():
        links[tree.joinpath(*name.split("."))] = root / folder
    for link, target in links.items():
        if link.is_symlink() and link.resolve() == target.resolve():
            continue
        link.unlink(missing_ok=True)
        link.symlink_to(target)


def source_paths(text: str, root: Path) -> str:
    """mypy's paths in the mirrored tree (``ikbench/bench/run/x.py``) as source paths."""
    for name, folder in sorted(package_dir(root).items(), key=lambda item: -len(item[0])):
        text = text.replace(name.replace(".", "/") + "/", folder + "/")
    return text


def main() -> int:
    installed_layout(ROOT, TREE)
    os.chdir(TREE)  # mypy finds ``ikbench`` in the working directory
    config, cache = str(ROOT / "pyproject.toml"), str(ROOT / ".mypy_cache")
    arguments = ["--config-file", config, "--cache-dir", cache, "-p", "ikbench"]
    stdout, stderr, status = api.run(arguments)
    sys.stdout.write(source_paths(stdout, ROOT))
    sys.stderr.write(stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
