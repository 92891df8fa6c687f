"""What native (C++) code writes to the process's standard error, collected instead of shown:
a library that reports its reasons only there (urdfdom's URDF parser) can have them quoted in
a Python exception."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Collect what is written to file descriptor 2 inside the block.

    Yields:
        A list that, once the block exits (normally or by an exception), holds the lines
        written (decoded, undecodable bytes replaced).
    """
    with tempfile.TemporaryFile() as sink:
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        lines: list[str] = []
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines += sink.read().decode(errors="replace").splitlines()
