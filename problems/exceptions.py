"""Typed exceptions raised while building robots, targets and problems."""

from __future__ import annotations

from typing import Any


class IkBenchError(Exception):
    """Base class of every error raised by ikbench."""


class ProblemDefinitionError(IkBenchError, ValueError):
    """A robot, target or problem was given an invalid value.

    Attributes:
        field: Dotted path of the offending field, e.g. ``targets[1].rotation``.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self) -> tuple[Any, ...]:
        # pickled as its two arguments (the default would call it with the text alone): it
        # crosses process boundaries, from a batch's or a run's worker processes
        return (type(self), (self.field, self.message), self.__dict__)


class UnknownFrameError(ProblemDefinitionError):
    """A target names a frame that the robot does not have."""


class UnknownRobotError(IkBenchError, KeyError):
    """No built-in robot has the requested name."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown robot"


class UnknownSuiteError(IkBenchError, KeyError):
    """No problem suite has the requested name."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown suite"
