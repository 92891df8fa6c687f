"""Compile the kernels of the compiled methods into the numba cache (run by ``make`` right
after installing, so that the first ``ikbench run`` or ``make test`` loads them instead of
compiling; ``make`` calls :func:`warm_up`), and load them once per process before any timed
solve (:func:`ensure_warm`, called by
:meth:`ikbench.methods.framework.compiled.CompiledMethod.prepare`, by the solve workers, and
by the parent process before it forks them, so that forked workers inherit the loaded
kernels instead of each loading them again).

The compiled methods are those whose :class:`~ikbench.methods.framework.interface.MethodInfo`
says ``compiled=True``, in the order of :func:`compiled_method_names`.

The modules a method declares slow to import (``MethodInfo.imports``) are imported by the
parent before it forks (:func:`preload_imports`), for the same reason."""

from __future__ import annotations

import contextlib
import importlib
import math
import threading
import time
from collections.abc import Iterable, Sequence

from ikbench.methods.framework.interface import method_info
from ikbench.methods.framework.registry import (
    UnknownMethodError,
    get_method_class,
    parse_method_spec,
    registered_methods,
    registry_signature,
)
from ikbench.problems import Problem, evaluate, paper_problems


def compiled_method_names() -> tuple[str, ...]:
    """The registered methods that declare compiled kernels, tightest speed goal first
    (registration order among equal goals; a method without a goal last)."""
    compiled = [(n, method_info(c)) for n, c in registered_methods().items()]
    compiled = [(n, info) for n, info in compiled if info.compiled]
    compiled.sort(key=lambda item: math.inf if item[1].speed_goal is None else item[1].speed_goal)
    return tuple(name for name, _ in compiled)


def warm_up(problem: Problem | None = None, names: Sequence[str] | None = None) -> float:
    """Solve ``problem`` (default: paper Test 1) once with each compiled method (or those
    of ``names``), and judge each result with the common evaluator (whose kernel every
    solve's verdict runs); the seconds it took."""
    start = time.perf_counter()
    problem = problem or paper_problems()[0]
    for name in compiled_method_names() if names is None else names:
        evaluate(problem, parse_method_spec(name).create().solve(problem).q)  # its kernel too
    return time.perf_counter() - start


_WARMED: set[str] = set()  # the compiled methods this process has warmed up (or inherited)
_CHECKED: list[tuple[int, int] | None] = [None]  # the registry those were listed from
_WARMING = [False]  # a warm-up is running (its solves' prepare calls ensure_warm again)
_LOCK = threading.RLock()


def ensure_warm() -> None:
    """:func:`warm_up` of every compiled method this process has not warmed up yet (a
    process forked after a warm-up inherits it; a method registered since, e.g. by a
    plugin, is warmed up on the next call, as is one whose warm-up raised)."""
    signature = registry_signature()
    if _CHECKED[0] == signature:  # a call per solve of a compiled method
        return
    with _LOCK:  # another thread waits for the warm-up; this one's own solves pass
        if _WARMING[0] or _CHECKED[0] == signature:
            return
        _WARMING[0] = True
        try:
            for name in compiled_method_names():
                if name not in _WARMED:
                    warm_up(names=[name])  # what it raises propagates; tried again next call
                    _WARMED.add(name)
            _CHECKED[0] = signature
        finally:
            _WARMING[0] = False


def preload_imports(names: Iterable[str]) -> None:
    """Import the modules the methods ``names`` declare slow to import
    (:attr:`~ikbench.methods.framework.interface.MethodInfo.imports`), so that the processes
    forked after this inherit them (the Robotics Toolbox takes 0.5-1.4 s to import, in every
    worker at its first solve and again after every restart). A method this process does
    not know, or a module that fails to import, is skipped: its solves import it themselves
    and their rows say what failed."""
    for name in dict.fromkeys(names):
        try:
            modules = method_info(get_method_class(name)).imports
        except UnknownMethodError:
            continue
        for module in modules:
            with contextlib.suppress(Exception):
                importlib.import_module(module)


if __name__ == "__main__":
    print(f"ikbench: compiled kernels ready in {warm_up():.1f} s")
