"""The shipped reference data: the SciPy references of the default suites, as a data file.

Solving the reference of every default-suite problem whose optimum is not known by
construction costs minutes of SciPy (about 500 s on two cores), which a first run would
otherwise pay before it can show a page. ``make reference`` solves them once
(``ikbench reference-data``) and writes them here, gzipped JSON keyed by problem content
hash, for the reference solver's settings tag (its algorithm version, starts and iteration
cap); :func:`ikbench.problems.reference_cache.reference_for` reads this file before solving. An
entry is used only when both the content hash and the tag match, so a changed problem
generator or reference algorithm falls back to solving (and the test that every default
problem has an entry fails until the data are rebuilt).

Format (``format`` 1)::

    {"format": 1, "settings": "v2-s6-i300", "built_on": "...",
     "references": {HASH: {"problem_id": ..., "level_energy": [...], "q_rad": [...],
                           "wall_time_s": ...}}}
"""

from __future__ import annotations

import gzip
import json
import math
import os
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

FORMAT = 1
DATA_PATH = Path(__file__).with_name("reference_data.json.gz")


class ReferenceDataError(ValueError):
    """The shipped reference data file is malformed (its path and the reason)."""


@cache
def _load(path: Path) -> tuple[str, Mapping[str, Mapping[str, Any]]]:
    """(settings tag, entries by content hash) of the data file at ``path``; none if absent."""
    if not path.is_file():
        return "", {}
    try:
        data = json.loads(gzip.decompress(path.read_bytes()))
        if data["format"] != FORMAT:
            raise ReferenceDataError(f"{path}: format {data['format']!r}, expected {FORMAT}")
        return str(data["settings"]), data["references"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if isinstance(exc, ReferenceDataError):
            raise
        raise ReferenceDataError(f"{path}: not a reference data file ({exc})") from exc


def shipped_entry(
    content_hash: str, settings_tag: str, n_levels: int, path: Path = DATA_PATH
) -> Mapping[str, Any] | None:
    """The shipped entry of a problem (by content hash) solved with ``settings_tag``, or None
    when there is none, its tag differs, or its level count does not match."""
    tag, entries = _load(path)
    entry = entries.get(content_hash) if tag == settings_tag else None
    if entry is None:
        return None
    energy = entry.get("level_energy")
    if not isinstance(energy, list) or len(energy) != n_levels:
        return None
    if not all(v is None or (isinstance(v, float | int) and math.isfinite(v)) for v in energy):
        return None
    return entry


def write_reference_data(
    entries: Mapping[str, Mapping[str, Any]],
    settings_tag: str,
    built_on: str,
    path: Path = DATA_PATH,
) -> Path:
    """Write ``entries`` (content hash -> entry) as the data file at ``path``, atomically,
    sorted by hash so that the same references give the same bytes."""
    record = {
        "format": FORMAT,
        "settings": settings_tag,
        "built_on": built_on,
        "references": {h: dict(entries[h]) for h in sorted(entries)},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    text = json.dumps(record, indent=0, sort_keys=True).encode()
    tmp.write_bytes(gzip.compress(text, compresslevel=9, mtime=0))
    tmp.replace(path)
    _load.cache_clear()
    return path


def shipped_hashes(path: Path = DATA_PATH) -> tuple[str, frozenset[str]]:
    """(settings tag, content hashes) of the data file."""
    tag, entries = _load(path)
    return tag, frozenset(entries)
