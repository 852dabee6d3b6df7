"""Find threads a test started and did not stop: Python threads and QThreads alike."""

from __future__ import annotations

import threading
import time
import weakref

_started_qthreads: weakref.WeakSet = weakref.WeakSet()
_qthread_patched = False


def _track_qthreads() -> None:
    """Record every QThread started from Python (QThread objects are invisible to `threading`)."""
    global _qthread_patched
    if _qthread_patched:
        return
    from PySide6.QtCore import QThread

    original = QThread.start

    def start(self, *args, **kwargs):
        _started_qthreads.add(self)
        return original(self, *args, **kwargs)

    QThread.start = start
    _qthread_patched = True


class ThreadGuard:
    """Snapshot of the running threads; `leftovers` names those started since."""

    def __init__(self) -> None:
        _track_qthreads()
        self._python_before = set(threading.enumerate())
        self._qt_before = {id(t) for t in _started_qthreads if _is_running(t)}

    def leftovers(self, grace_s: float = 0.0) -> list[str]:
        """Threads still running after waiting up to ``grace_s`` seconds for them to end."""
        deadline = time.monotonic() + grace_s
        while True:
            # A _DummyThread is a thread Python did not start (an idle QThreadPool worker that
            # once logged); busy pool workers are counted below.
            names = [f"thread {t.name!r}" for t in threading.enumerate()
                     if t not in self._python_before and t.is_alive() and not isinstance(t, threading._DummyThread)]
            names += [
                f"QThread {type(t).__name__} {t.objectName()!r}"
                for t in list(_started_qthreads)
                if id(t) not in self._qt_before and _is_running(t)
            ]
            pooled = _active_pool_threads()
            if pooled:
                names.append(f"{pooled} QThreadPool worker(s)")
            if not names or time.monotonic() >= deadline:
                return names
            time.sleep(0.02)


def _is_running(thread) -> bool:
    try:
        return bool(thread.isRunning())
    except RuntimeError:  # the C++ object is gone, so is its thread
        return False


def _active_pool_threads() -> int:
    from PySide6.QtCore import QThreadPool

    return QThreadPool.globalInstance().activeThreadCount()
