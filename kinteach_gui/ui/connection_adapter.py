"""The Qt side of `ConnectionListener`: engine callbacks from any thread become queued signals."""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal


class QtConnectionListener(QObject):
    """Implements `kinteach_gui.engine.connection.ConnectionListener` with signals.

    The engine calls the methods from its own thread; Qt queues the signals to the thread this
    object lives in (the GUI thread), so slots never run on the engine thread.
    """

    progress = Signal(str)
    succeeded = Signal(str)
    failed = Signal(str)

    def connection_progress(self, text: str) -> None:
        self.progress.emit(text)

    def connection_succeeded(self, summary: str) -> None:
        self.succeeded.emit(summary)

    def connection_failed(self, reason: str) -> None:
        self.failed.emit(reason)
