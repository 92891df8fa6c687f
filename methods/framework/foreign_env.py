"""Methods in environments of their own: a library whose dependencies conflict with ours
(placo needs pin 3.8 and numpy < 2.4) runs in a virtual environment under the user cache,
in a process of its own, and the problem crosses as data.

**An environment** (:class:`ForeignEnvironment`) is declared by two files shipped in
:mod:`ikbench.methods.environments`: ``<name>.txt``, its constraints (every pinned
distribution is installed, and its version recorded with the rows), and
``<name>_side.py``, the module its interpreter runs (no ikbench import). ``ikbench env
create <name>`` (:meth:`ForeignEnvironment.create`) makes it in
``environments/<name>`` of the user cache (``platformdirs``; ``$IKBENCH_ENVIRONMENTS``
instead when set).
Where it is missing, a method that declares it (``Capabilities(environment=name)``) gets
``not_applicable`` rows whose message names that command.

**The process** (:class:`ForeignProcess`): one per environment and main-side process
(each pool worker has its own), started on first use: ``<env>/bin/python runner.py
<name>_side`` (:mod:`ikbench.methods.environments.runner`), length-prefixed pickles over
its stdin and stdout (:mod:`ikbench.methods.environments.wire`). One process serves
every prepared structure of its environment (a worker may keep hundreds of prepared
solvers; one interpreter each would not scale), each known by an id. A process that dies
(a crash in the library, a kill) makes the query that saw it fail with
:class:`ForeignProcessDied` (its exit code and the tail of its stderr); the next query
starts a fresh process and prepares its structure there again (that once inside its
timer). It ends at the end of its stdin: when the main process closes it, exits, or dies.

**Prepared structures** (:class:`ForeignStructure`): the ``prepare`` payload is kept on
the main side, so that a fresh process can be prepared again.
"""

from __future__ import annotations

import atexit
import itertools
import os
import subprocess
import tempfile
import threading
import venv
import weakref
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import IO, Any

from platformdirs import user_cache_dir

from ikbench.methods.environments import wire
from ikbench.problems.exceptions import IkBenchError

ENVIRONMENTS_ENV = "IKBENCH_ENVIRONMENTS"
ENVIRONMENTS_DIR = Path(__file__).resolve().parents[1] / "environments"
RUNNER = ENVIRONMENTS_DIR / "runner.py"
STDERR_TAIL_CHARS = 1500  # of a dead process's stderr, in its error message
VERSION_PREFIX = "-env:"  # a row's version key of an environment's distribution: placo-env:pin


class ForeignEnvironmentError(IkBenchError, RuntimeError):
    """An environment that is not declared, or cannot be created."""


class ForeignProcessDied(IkBenchError, RuntimeError):
    """The foreign process ended (crashed, was killed) before it answered."""


class ForeignSideError(IkBenchError, RuntimeError):
    """The foreign side raised while answering (its type, message and place)."""


def environments_root() -> Path:
    """Where environments live: ``$IKBENCH_ENVIRONMENTS``, else ``environments`` in the user
    cache directory of ikbench. Not under ``$IKBENCH_CACHE``: that cache is disposable (the
    tests point it at a fresh folder), an environment is an installation."""
    return Path(_environments_root_text())


def _environments_root_text() -> str:
    """:func:`environments_root` as text (joined without ``pathlib``: asked before every
    solve of a foreign method, :meth:`ForeignEnvironment.exists`)."""
    root = os.environ.get(ENVIRONMENTS_ENV)
    return root or os.path.join(user_cache_dir("ikbench"), "environments")


@dataclass(frozen=True)
class ForeignEnvironment:
    """A declared environment (see the module docstring).

    Attributes:
        name: Its name (``placo``): the files ``<name>.txt`` and ``<name>_side.py``.
    """

    name: str

    @property
    def constraints_file(self) -> Path:
        """The constraints it is created from (shipped with the package)."""
        return ENVIRONMENTS_DIR / f"{self.name}.txt"

    @property
    def side_module(self) -> str:
        """The module its interpreter serves (beside :data:`RUNNER`)."""
        return f"{self.name}_side"

    @property
    def directory(self) -> Path:
        """Where it lives: ``<environments root>/<name>`` (:func:`environments_root`)."""
        return environments_root() / self.name

    @property
    def interpreter(self) -> Path:
        """Its Python interpreter."""
        return self.directory / "bin" / "python"

    @property
    def pinned(self) -> tuple[str, ...]:
        """The distributions its constraints file pins (``name==version`` lines)."""
        names = []
        for line in self.constraints_file.read_text(encoding="utf-8").splitlines():
            line = line.split("#", 1)[0].strip()
            if "==" in line:
                names.append(line.split("==", 1)[0].strip())
        return tuple(names)

    @property
    def create_command(self) -> str:
        """The command that creates it."""
        return f"ikbench env create {self.name}"

    def exists(self) -> bool:
        """Whether its interpreter (:attr:`interpreter`) is there (created and not
        removed). Asked before every solve of its methods: the path is joined as text
        (about a sixth of the time of the ``pathlib`` one)."""
        interpreter = os.path.join(_environments_root_text(), self.name, "bin", "python")
        return os.path.isfile(interpreter) and os.access(interpreter, os.X_OK)

    def missing_message(self) -> str:
        """What a method in a missing environment says (the command that creates it)."""
        return (
            f"runs in its own environment {self.name!r}, which is not created "
            f"(no {self.interpreter}): create it with `{self.create_command}` "
            "(or `make reference`)"
        )

    def create(self, python: str | None = None, quiet: bool = True) -> Path:
        """Create (or update) the environment from its constraints file; returns its
        interpreter. Raises :class:`ForeignEnvironmentError` when pip fails (its output)."""
        if not self.constraints_file.is_file():
            raise ForeignEnvironmentError(f"no constraints file {self.constraints_file}")
        if python is None:
            venv.EnvBuilder(with_pip=True, clear=False).create(self.directory)
        else:
            made = subprocess.run(
                [python, "-m", "venv", str(self.directory)], capture_output=True, text=True
            )
            if made.returncode != 0:
                raise ForeignEnvironmentError(
                    f"{python} -m venv {self.directory} failed: {made.stderr.strip()[-2000:]}"
                )
        command = [str(self.interpreter), "-m", "pip", "install", "--disable-pip-version-check"]
        command += ["-q"] if quiet else []
        command += ["-c", str(self.constraints_file), *self.pinned]
        done = subprocess.run(command, capture_output=quiet, text=True, check=False)
        if done.returncode != 0:
            output = (done.stdout or "") + (done.stderr or "")
            raise ForeignEnvironmentError(
                f"pip could not create environment {self.name!r} in {self.directory}:\n"
                + output[-4000:]
            )
        return self.interpreter

    def site_packages(self) -> list[str]:
        """Its site-packages folders (where its distributions' metadata lie)."""
        return [str(p) for p in sorted(self.directory.glob("lib/python*/site-packages"))]

    def python_version(self) -> str:
        """Its Python version, from ``pyvenv.cfg`` ("not installed" when missing)."""
        try:
            text = (self.directory / "pyvenv.cfg").read_text(encoding="utf-8")
        except OSError:
            return "not installed"
        for line in text.splitlines():
            key, _, value = line.partition("=")
            if key.strip() in ("version", "version_info"):
                return value.strip()
        return "?"

    def version(self, distribution: str) -> str:
        """The installed version of ``distribution`` in this environment, read from its
        metadata without starting it ("not installed" when missing)."""
        if distribution == "python":
            return self.python_version()
        for found in metadata.distributions(path=self.site_packages()):
            name = found.metadata["Name"] or ""
            if name.lower().replace("_", "-") == distribution.lower().replace("_", "-"):
                return found.version
        return "not installed"

    def version_keys(self) -> tuple[str, ...]:
        """The row version keys of this environment: ``<name>-env:<dist>`` for every pinned
        distribution and its Python (see :func:`foreign_version`)."""
        return tuple(f"{self.name}{VERSION_PREFIX}{d}" for d in (*self.pinned, "python"))


def declared_environments() -> dict[str, ForeignEnvironment]:
    """Every environment shipped in :mod:`ikbench.methods.environments`, by name."""
    found = {}
    for constraints in sorted(ENVIRONMENTS_DIR.glob("*.txt")):
        if (ENVIRONMENTS_DIR / f"{constraints.stem}_side.py").is_file():
            found[constraints.stem] = ForeignEnvironment(constraints.stem)
    return found


def environment_named(name: str) -> ForeignEnvironment:
    """The declared environment ``name``; :class:`ForeignEnvironmentError` naming the
    declared ones otherwise."""
    known = declared_environments()
    if name not in known:
        raise ForeignEnvironmentError(
            f"no environment {name!r}; declared: {', '.join(known) or 'none'}"
        )
    return known[name]


def foreign_version(key: str) -> str | None:
    """The version of a row version key ``<env>-env:<dist>`` (None: not such a key)."""
    env, sep, distribution = key.partition(VERSION_PREFIX)
    if not sep or env not in declared_environments():
        return None
    return ForeignEnvironment(env).version(distribution)


class ForeignProcess:
    """One running foreign interpreter of an environment (see the module docstring).

    Attributes:
        environment: The environment it runs in.
        generation: How many processes were started (a structure prepared in an earlier
            one is prepared again).
    """

    def __init__(self, environment: ForeignEnvironment, side_module: str | None = None):
        self.environment = environment
        self.side_module = side_module or environment.side_module
        self.generation = 0
        self._process: subprocess.Popen[bytes] | None = None
        self._stderr: IO[bytes] | None = None
        self._lock = threading.Lock()
        self.pending_drops: list[Any] = []  # ids of structures garbage-collected meanwhile

    @property
    def alive(self) -> bool:
        """Whether its process runs."""
        return self._process is not None and self._process.poll() is None

    @property
    def pid(self) -> int | None:
        """Its process id (None: not started)."""
        return None if self._process is None else self._process.pid

    def _start(self) -> None:
        if not self.environment.exists():
            raise ForeignEnvironmentError(
                f"{self.environment.name!r}: {self.environment.missing_message()}"
            )
        stderr = tempfile.TemporaryFile()
        try:
            self._process = subprocess.Popen(
                [str(self.environment.interpreter), str(RUNNER), self.side_module],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
                cwd=tempfile.gettempdir(),
            )
        except OSError as exc:
            stderr.close()
            raise ForeignEnvironmentError(
                f"{self.environment.name!r}: cannot start {self.environment.interpreter}: {exc}"
            ) from exc
        self._stderr = stderr
        self.generation += 1

    def _died(self, why: BaseException) -> ForeignProcessDied:
        """The error of a process that ended mid-request: its exit code and stderr's tail."""
        process, code = self._process, None
        if process is not None:
            try:
                code = process.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                process.kill()
                code = process.wait()
        tail = ""
        if self._stderr is not None:
            self._stderr.seek(0)
            tail = self._stderr.read().decode("utf-8", "replace")[-STDERR_TAIL_CHARS:].strip()
        self._discard()
        return ForeignProcessDied(
            f"the {self.environment.name!r} environment's process died "
            f"(exit code {code}; {type(why).__name__}: {why})"
            + (f"; its stderr ends: {tail}" if tail else "")
        )

    def _discard(self) -> None:
        streams = () if self._process is None else (self._process.stdin, self._process.stdout)
        for stream in streams:
            try:
                if stream is not None:
                    stream.close()
            except OSError:
                pass
        if self._stderr is not None:
            self._stderr.close()
        self._process, self._stderr = None, None

    def request(self, message: dict[str, Any]) -> Any:
        """Send one request and return the value of its reply (starting the process if
        needed). Raises :class:`ForeignProcessDied` or :class:`ForeignSideError`."""
        with self._lock:
            if not self.alive:
                if self._process is not None:
                    raise self._died(RuntimeError("found ended before the request"))
                self._start()
            process = self._process
            assert process is not None and process.stdin is not None and process.stdout is not None
            try:
                while self.pending_drops:
                    wire.send(process.stdin, {"op": "drop", "id": self.pending_drops.pop()})
                    wire.receive(process.stdout)
                wire.send(process.stdin, message)
                reply = wire.receive(process.stdout)
            except (OSError, EOFError) as exc:
                raise self._died(exc) from None
        if not reply.get("ok"):
            raise ForeignSideError(str(reply.get("error")))
        return reply.get("value")

    def close(self) -> None:
        """End the process (end of its stdin, then a kill if it lingers)."""
        with self._lock:
            process = self._process
            if process is None:
                return
            try:
                if process.stdin is not None:
                    process.stdin.close()
                process.wait(timeout=2.0)
            except (OSError, subprocess.TimeoutExpired):
                process.kill()
                process.wait()
            self._discard()

    def forget_after_fork(self) -> None:
        """In a forked child: drop the parent's pipes without touching its process."""
        self._lock = threading.Lock()
        self.pending_drops = []
        self._discard()
        self.generation += 1  # structures must be prepared again in the child's own process


_PROCESSES: dict[str, ForeignProcess] = {}


def foreign_process(environment: ForeignEnvironment) -> ForeignProcess:
    """This process's :class:`ForeignProcess` of ``environment`` (created on first use)."""
    process = _PROCESSES.get(environment.name)
    if process is None:
        process = _PROCESSES[environment.name] = ForeignProcess(environment)
    return process


def close_all() -> None:
    """End every foreign process of this process (at exit)."""
    for process in list(_PROCESSES.values()):
        process.close()


def _after_fork_in_child() -> None:
    for process in _PROCESSES.values():
        process.forget_after_fork()


atexit.register(close_all)
os.register_at_fork(after_in_child=_after_fork_in_child)

_IDS = itertools.count(1)


class ForeignStructure:
    """A structure prepared in the foreign process: prepared on construction (outside any
    timer), asked queries by :meth:`solve`, prepared again in a fresh process after one
    died."""

    def __init__(self, environment: ForeignEnvironment, payload: dict[str, Any]):
        self.process = foreign_process(environment)
        self.payload = payload
        self.id = (os.getpid(), next(_IDS))
        self._generation = -1
        self._prepare()
        weakref.finalize(self, _drop, self.process, self.id)

    def _prepare(self) -> None:
        self.process.request({"op": "prepare", "id": self.id, "payload": self.payload})
        self._generation = self.process.generation

    def solve(self, query: dict[str, Any]) -> Any:
        """The foreign side's answer to ``query`` (see :meth:`ForeignProcess.request`)."""
        if self._generation != self.process.generation or not self.process.alive:
            self._prepare()
        return self.process.request({"op": "solve", "id": self.id, "query": query})

    def call(self, method: str, *args: Any) -> Any:
        """A public method of the foreign structure (e.g. the tests' forward kinematics)."""
        if self._generation != self.process.generation or not self.process.alive:
            self._prepare()
        return self.process.request({"op": "call", "id": self.id, "method": method, "args": args})


def _drop(process: ForeignProcess, structure_id: Any) -> None:
    """Have the foreign process forget a structure with the next request (a finalizer may
    run in the middle of one, so it only queues the id)."""
    process.pending_drops.append(structure_id)
