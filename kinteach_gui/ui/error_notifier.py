"""One route for every uncaught exception, from any thread, to a readable message.

`ErrorNotifier.install` replaces ``sys.excepthook`` (the GUI thread, Qt slots) and
``threading.excepthook`` (worker threads). Both hooks only describe the error and emit a
signal; the queued connection brings it to the GUI thread, which logs it and shows it in one
non-blocking dialog. Errors arriving while the dialog is open are added to it instead of
stacking dialogs.
"""

from __future__ import annotations

import logging
import sys
import threading
from types import TracebackType

from PySide6.QtCore import QObject, Qt, Signal, Slot
from PySide6.QtWidgets import QMessageBox, QWidget

from kinteach_gui.core.crash_report import ErrorReport, describe

log = logging.getLogger(__name__)

KEEP_REPORTS = 100


class ErrorNotifier(QObject):
    """Shows uncaught exceptions to the user; create it in the GUI thread."""

    reported = Signal(object)  # ErrorReport, from any thread

    def __init__(self, parent_window: QWidget | None = None) -> None:
        super().__init__()
        self._parent_window = parent_window
        self._previous_excepthook = None
        self._previous_threading_hook = None
        self._dialog: QMessageBox | None = None
        self._more = 0
        #: The most recent reports, newest last (at most `KEEP_REPORTS`).
        self.reports: list[ErrorReport] = []
        self.reported.connect(self._show, Qt.ConnectionType.QueuedConnection)

    @property
    def dialog(self) -> QMessageBox | None:
        """The open error dialog, if any."""
        return self._dialog

    def set_parent_window(self, window: QWidget | None) -> None:
        """Dialogs open over this window (the one the user is looking at)."""
        self._parent_window = window

    def install(self) -> None:
        """Route ``sys.excepthook`` and ``threading.excepthook`` here until `uninstall`."""
        if self._previous_excepthook is not None:
            return
        self._previous_excepthook = sys.excepthook
        self._previous_threading_hook = threading.excepthook
        sys.excepthook = self._excepthook
        threading.excepthook = self._threading_excepthook

    def uninstall(self) -> None:
        """Restore the hooks that were there before `install`."""
        if self._previous_excepthook is None:
            return
        sys.excepthook = self._previous_excepthook
        threading.excepthook = self._previous_threading_hook
        self._previous_excepthook = None
        self._previous_threading_hook = None

    def report(self, report: ErrorReport) -> None:
        """Show a report; safe to call from any thread."""
        self.reported.emit(report)

    def _excepthook(
        self, exc_type: type[BaseException], exc: BaseException, tb: TracebackType | None
    ) -> None:
        if issubclass(exc_type, KeyboardInterrupt):
            self._previous_excepthook(exc_type, exc, tb)
            return
        self.report(describe(exc_type, exc, tb))

    def _threading_excepthook(self, args: threading.ExceptHookArgs) -> None:
        if args.exc_type is SystemExit:
            return
        name = args.thread.name if args.thread is not None else None
        self.report(describe(args.exc_type, args.exc_value, args.exc_traceback, thread_name=name))

    @Slot(object)
    def _show(self, report: ErrorReport) -> None:
        self.reports = [*self.reports[-(KEEP_REPORTS - 1):], report]
        log.error("%s: %s\n%s", report.title, report.message, report.details)
        if self._dialog is not None:
            self._more += 1
            self._dialog.setInformativeText(f"{self._more} more error(s) since; see the details.")
            self._dialog.setDetailedText(f"{self._dialog.detailedText()}\n\n--- {report.message}\n{report.details}")
            return
        dialog = QMessageBox(self._parent_window)
        dialog.setIcon(QMessageBox.Icon.Critical if report.defect else QMessageBox.Icon.Warning)
        dialog.setWindowTitle(report.title)
        dialog.setText(report.message)
        dialog.setDetailedText(report.details)
        dialog.setStandardButtons(QMessageBox.StandardButton.Ok)
        dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        dialog.finished.connect(self._dialog_closed)
        self._dialog = dialog
        dialog.open()

    @Slot()
    def _dialog_closed(self) -> None:
        self._dialog = None
        self._more = 0
