"""Turn an exception into words for the user plus details for a bug report."""

from __future__ import annotations

import platform
import traceback
from dataclasses import dataclass
from types import TracebackType

from kinteach_gui import __version__
from kinteach_gui.core.errors import KinTeachError


@dataclass(frozen=True, slots=True)
class ErrorReport:
    """What the user reads (``title``, ``message``) and what a developer needs (``details``).

    ``defect`` is true for errors KinTeach did not anticipate (bugs), false for known problems.
    """

    title: str
    message: str
    details: str
    defect: bool


def describe(
    exc_type: type[BaseException],
    exc: BaseException | None,
    tb: TracebackType | None,
    thread_name: str | None = None,
) -> ErrorReport:
    """Describe an exception caught by a global hook.

    A `KinTeachError` is a known problem: its message already says what is wrong and what to
    do. Anything else is a defect, reported as such with the traceback in ``details``.
    """
    where = f" in thread {thread_name!r}" if thread_name else ""
    text = str(exc) if exc is not None and str(exc) else exc_type.__name__
    defect = not isinstance(exc, KinTeachError)
    if not defect:
        title = "KinTeach could not do that"
        message = text
    else:
        title = "KinTeach hit an unexpected error"
        message = (
            f"{exc_type.__name__}{where}: {text}\n\n"
            "The robot was not moved by this error. Save your work if you can; "
            "the details below help the developers fix it."
        )
    trace = "".join(traceback.format_exception(exc_type, exc, tb))
    details = (
        f"KinTeach {__version__}, Python {platform.python_version()} on {platform.platform()}"
        f"{where}\n\n{trace}"
    )
    return ErrorReport(title, message, details, defect)

