"""Every uncaught exception, in any thread, reaches the user as one readable message."""

from __future__ import annotations

import sys
import threading

import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QMessageBox

from kinteach_gui.core.errors import InputError
from kinteach_gui.ui.error_notifier import ErrorNotifier


@pytest.fixture
def notifier(qtbot):
    installed = ErrorNotifier()
    installed.install()
    yield installed
    installed.uninstall()
    if installed.dialog is not None:
        installed.dialog.close()


def _raise_in_thread(exc: BaseException, name: str) -> None:
    def work() -> None:
        raise exc

    thread = threading.Thread(target=work, name=name)
    thread.start()
    thread.join()


def test_a_worker_thread_error_is_shown_in_the_gui_thread(notifier: ErrorNotifier, qtbot) -> None:
    _raise_in_thread(ZeroDivisionError("division by zero"), "recorder")
    qtbot.waitUntil(lambda: notifier.dialog is not None)
    dialog = notifier.dialog
    assert dialog.isVisible()
    assert dialog.thread() == QApplication.instance().thread()
    assert dialog.icon() == QMessageBox.Icon.Critical
    assert dialog.text().startswith("ZeroDivisionError in thread 'recorder': division by zero")
    assert "The robot was not moved by this error." in dialog.text()
    assert "Traceback (most recent call last)" in dialog.detailedText()
    assert "in work" in dialog.detailedText()


def test_an_error_in_a_qt_slot_goes_the_same_route(notifier: ErrorNotifier, qtbot) -> None:
    def slot() -> None:
        raise KeyError("joint 'wrist_4_joint'")

    QTimer.singleShot(0, slot)
    qtbot.waitUntil(lambda: notifier.dialog is not None)
    assert notifier.dialog.text().startswith("KeyError: \"joint 'wrist_4_joint'\"")


def test_a_known_problem_is_shown_as_its_own_message(notifier: ErrorNotifier, qtbot) -> None:
    message = "the bag has no /joint_states topic; topics found: /tf, /rosout"
    _raise_in_thread(InputError(message), "import")
    qtbot.waitUntil(lambda: notifier.dialog is not None)
    assert notifier.dialog.text() == message
    assert notifier.dialog.icon() == QMessageBox.Icon.Warning
    assert notifier.dialog.windowTitle() == "KinTeach could not do that"


def test_a_burst_of_errors_opens_one_dialog(notifier: ErrorNotifier, qtbot) -> None:
    for index in range(3):
        _raise_in_thread(RuntimeError(f"failure {index}"), f"worker-{index}")
    qtbot.waitUntil(lambda: len(notifier.reports) == 3)
    assert notifier.dialog.text().startswith("RuntimeError in thread 'worker-0': failure 0")
    assert notifier.dialog.informativeText() == "2 more error(s) since; see the details."
    assert "failure 2" in notifier.dialog.detailedText()
    notifier.dialog.done(0)
    assert notifier.dialog is None
    _raise_in_thread(RuntimeError("after closing"), "worker-4")
    qtbot.waitUntil(lambda: notifier.dialog is not None)
    assert notifier.dialog.informativeText() == ""


def test_uninstall_restores_the_previous_hooks(qtbot) -> None:
    before = (sys.excepthook, threading.excepthook)
    notifier = ErrorNotifier()
    notifier.install()
    assert (sys.excepthook, threading.excepthook) != before
    notifier.uninstall()
    assert (sys.excepthook, threading.excepthook) == before
