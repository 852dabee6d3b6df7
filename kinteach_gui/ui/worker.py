"""Run a slow function off the GUI thread and get its result (or its error) back as a signal."""

from __future__ import annotations

import logging
import traceback
from collections.abc import Callable

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal, Slot

from kinteach_gui.core.errors import KinTeachError

log = logging.getLogger(__name__)


class Job(QObject):
    """One background call: ``finished(result)`` or ``failed(message)``, delivered in the GUI thread.

    ``running`` turns False in the GUI thread just before either signal, so a screen that
    sees ``running`` False has its result. Errors of the `KinTeachError` family and `OSError`
    come back as their message (what the user can fix); anything else is a defect, logged with
    its traceback.
    """

    finished = Signal(object)
    failed = Signal(str)
    _done = Signal(bool, object)  # from the pool thread: (ok, result or message)

    def __init__(self, function: Callable[[], object], parent: QObject | None = None) -> None:
        super().__init__(parent)
        self._function = function
        self.running = False
        self._done.connect(self._deliver)  # queued: this object lives in the GUI thread

    def start(self) -> None:
        self.running = True
        QThreadPool.globalInstance().start(_Runnable(self))

    def _run(self) -> None:
        try:
            outcome = (True, self._function())
        except KinTeachError as exc:
            outcome = (False, str(exc))
        except OSError as exc:  # a file moved, deleted or unreadable meanwhile: say which
            outcome = (False, f"{exc.filename or 'a file'}: {exc.strerror or exc}")
        except Exception as exc:  # a defect: report it, keep the screen usable
            log.error("background job failed\n%s", traceback.format_exc())
            outcome = (False, f"internal error ({type(exc).__name__}: {exc}); details are in the log")
        try:
            self._done.emit(*outcome)
        except RuntimeError:  # the screen that asked was closed meanwhile: nobody to tell
            log.debug("a background job finished after its screen was closed")

    @Slot(bool, object)
    def _deliver(self, ok: bool, payload: object) -> None:
        self.running = False
        if ok:
            self.finished.emit(payload)
        else:
            self.failed.emit(payload)


class _Runnable(QRunnable):
    def __init__(self, job: Job) -> None:
        super().__init__()
        self._job = job

    def run(self) -> None:
        self._job._run()
