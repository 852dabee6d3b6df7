"""A test double of the engine's `EngineLink` that answers from its own thread, as the engine will."""

from __future__ import annotations

import threading

from kinteach_gui.engine.connection import ConnectionListener, ConnectionSettings


class ThreadedFakeLink:
    """Connects after ``delay_s`` in a worker thread, or fails with ``fail_with``.

    Records what it was asked (``requests``, ``stops``) and which thread reported.
    """

    def __init__(self, delay_s: float = 0.05, fail_with: str | None = None, unavailable: dict[str, str] | None = None):
        self.delay_s = delay_s
        self.fail_with = fail_with
        self.unavailable = unavailable or {}
        self.requests: list[ConnectionSettings] = []
        self.stops = 0
        self.worker_thread_ids: list[int] = []
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None

    def unavailable_reason(self, backend_id: str) -> str | None:
        return self.unavailable.get(backend_id)

    def start_connect(self, settings: ConnectionSettings, listener: ConnectionListener) -> None:
        self.requests.append(settings)
        self._cancel.clear()
        self._thread = threading.Thread(target=self._work, args=(listener,), name="fake-connect")
        self._thread.start()

    def _work(self, listener: ConnectionListener) -> None:
        self.worker_thread_ids.append(threading.get_ident())
        listener.connection_progress("Starting the simulation…")
        if self._cancel.wait(self.delay_s):
            listener.connection_cancelled()
        elif self.fail_with is not None:
            listener.connection_failed(self.fail_with)
        else:
            listener.connection_succeeded("Connected; first robot state received.")

    def cancel_connect(self) -> None:
        self._cancel.set()

    def stop(self) -> None:
        self.stops += 1

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join(5)
