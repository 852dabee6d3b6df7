"""One exception hierarchy for the whole application.

Every message says what was wrong and what would have been valid. ``exit_code`` is the
command-line exit status of docs/command-line.md for errors of that kind.
"""

from __future__ import annotations

from collections.abc import Iterable


class KinTeachError(Exception):
    """Base class of every error KinTeach raises on purpose."""

    #: docs/command-line.md: 2 means bad input or usage.
    exit_code: int = 2


class InputError(KinTeachError, ValueError):
    """A value given by the user or read from a file is not acceptable."""

    exit_code = 2


class UnknownChoiceError(InputError, KeyError):
    """A name is not one of a fixed set of choices; the message lists the valid ones."""

    def __init__(self, what: str, given: object, valid: Iterable[str]) -> None:
        self.what = what
        self.given = given
        self.valid = tuple(valid)
        super().__init__(f"unknown {what} {given!r}; valid: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would otherwise print the repr of the message
        return str(self.args[0])


class ValidationFailed(KinTeachError):
    """A check ran and said no (a plan is unsafe, a file is inconsistent)."""

    exit_code = 1


class RobotConnectionError(KinTeachError):
    """A robot or simulation could not be reached, or the connection was lost."""

    exit_code = 3


class BackendUnavailable(RobotConnectionError):
    """The chosen robot backend is not part of this installation."""


class ConnectionCancelled(RobotConnectionError):
    """The operator cancelled a connection attempt; nothing was started."""


class EngineRefused(KinTeachError):
    """The engine will not do what was asked in its present state; the message says why and what would work."""

    exit_code = 3
