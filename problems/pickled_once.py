"""Immutable values that pickle once and restore once per process.

Jobs sent to workers each carry their problem's robot. Without this, every job would pay the
model's serialisation and, in the worker, build a fresh Robot whose per-robot caches (the
libraries' chains, compiled templates) start empty.
"""

from __future__ import annotations

import hashlib
import pickle
from typing import Any

# this process's values restored from a pickle (or pickled here), by class and digest
_RESTORED: dict[tuple[type, str], Any] = {}


class PickledOnce:
    """Mixin of an immutable class: its instances are serialised once (the bytes kept on the
    instance), and the pickles of equal bytes restore to one shared instance per process
    (safe because the instances never change)."""

    def __reduce__(self) -> tuple:
        pickled = self.__dict__.get("_pickled")
        if pickled is None:
            state = {k: v for k, v in self.__dict__.items() if k != "_pickled"}
            payload = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
            pickled = (hashlib.sha256(payload).hexdigest(), payload)
            object.__setattr__(self, "_pickled", pickled)
            _RESTORED.setdefault((type(self), pickled[0]), self)  # forked workers inherit it
        return (_restore, (type(self), *pickled))


def _restore(cls: type, digest: str, payload: bytes) -> Any:
    """The instance of a pickle: the one already restored in this process from the same bytes,
    else a new one."""
    value = _RESTORED.get((cls, digest))
    if value is None:
        value = object.__new__(cls)
        value.__dict__.update(pickle.loads(payload))
        object.__setattr__(value, "_pickled", (digest, payload))
        _RESTORED[(cls, digest)] = value
    return value
