"""The test harness enforces what DEVELOPERS.md promises: warnings are errors, threads are stopped."""

from __future__ import annotations

import threading
import warnings

import pytest
from PySide6.QtCore import QThread

from tests.threadguard import ThreadGuard


def test_a_warning_from_our_code_is_an_error() -> None:
    with pytest.raises(UserWarning, match="stale parameter"):
        warnings.warn_explicit("stale parameter", UserWarning, "kinteach_gui/motion/dmp.py", 1, module="kinteach_gui.motion.dmp")


def test_a_warning_from_elsewhere_is_not() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        warnings.warn_explicit("elsewhere", UserWarning, "numpy/x.py", 1, module="numpy.x")
    assert [str(w.message) for w in caught] == ["elsewhere"]


def test_the_guard_names_a_python_thread_left_running() -> None:
    guard = ThreadGuard()
    release = threading.Event()
    thread = threading.Thread(target=release.wait, name="left-behind")
    thread.start()
    try:
        assert guard.leftovers() == ["thread 'left-behind'"]
    finally:
        release.set()
        thread.join()
    assert guard.leftovers() == []


class _Sleeper(QThread):
    def run(self) -> None:
        self.msleep(300)


def test_the_guard_names_a_qthread_left_running(qtbot) -> None:
    guard = ThreadGuard()
    thread = _Sleeper()
    thread.setObjectName("camera")
    thread.start()
    try:
        assert guard.leftovers() == ["QThread _Sleeper 'camera'"]
    finally:
        thread.wait()
    assert guard.leftovers() == []
