"""The Qt side of the engine's listener protocols: callbacks from any thread become queued signals.

The engine calls these methods from its own thread; Qt queues the signals to the thread the
adapter lives in (the GUI thread), so slots never run on the engine thread and the engine
never waits for a widget.
"""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal


class QtConnectionListener(QObject):
    """Implements `kinteach_gui.engine.connection.ConnectionListener` with signals."""

    progress = Signal(str)
    succeeded = Signal(str)
    failed = Signal(str)
    cancelled = Signal()

    def connection_progress(self, text: str) -> None:
        self.progress.emit(text)

    def connection_succeeded(self, summary: str) -> None:
        self.succeeded.emit(summary)

    def connection_failed(self, reason: str) -> None:
        self.failed.emit(reason)

    def connection_cancelled(self) -> None:
        self.cancelled.emit()


class QtEngineListener(QObject):
    """Implements `kinteach_gui.engine.engine.EngineListener` with signals.

    ``status`` carries a frozen `EngineStatus` (on state changes and messages only: high-rate
    data is polled, never signalled); ``event`` carries a frozen `EngineEvent`.
    """

    status = Signal(object)
    event = Signal(object)

    def engine_status(self, status) -> None:
        self.status.emit(status)

    def engine_event(self, event) -> None:
        self.event.emit(event)
