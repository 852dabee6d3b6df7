"""Connect screen → main window, driven through the engine link as the engine will drive it."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLineEdit

from kinteach_gui.engine.events import EventKind
from kinteach_gui.ui.app import NO_BACKEND_REASON, AppController, LaunchOptions
from kinteach_gui.ui.error_notifier import ErrorNotifier
from kinteach_gui.ui.settings import open_settings
from tests.fakes import ThreadedFakeLink


@pytest.fixture
def make_controller(qtbot):
    made: list[tuple[AppController, ThreadedFakeLink | None]] = []

    def make(link: ThreadedFakeLink | None, options: LaunchOptions) -> AppController:
        controller = AppController(open_settings(), link, ErrorNotifier())
        qtbot.addWidget(controller.connect_screen)
        controller.show_first_screen(options)
        made.append((controller, link))
        return controller

    yield make
    for controller, link in made:
        if link is not None:
            link.join()
        if controller.main_window is not None:
            controller.main_window.close()


def test_no_backend_means_nothing_to_connect(make_controller, tmp_path: Path) -> None:
    controller = make_controller(None, LaunchOptions(robot="ur3", backend="sim", workspace=tmp_path))
    screen = controller.connect_screen
    assert not screen.connect_button.isEnabled()
    assert not screen.start_button.isEnabled()
    assert screen.status_label.text() == f"Cannot connect: {NO_BACKEND_REASON}"
    assert controller.main_window is None


def test_connect_in_the_background_then_start(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink(delay_s=0.1)
    controller = make_controller(link, LaunchOptions(workspace=tmp_path))
    screen = controller.connect_screen
    screen.set_choices(robot="ur3")
    qtbot.mouseClick(screen.connect_button, Qt.MouseButton.LeftButton)

    assert not screen.connect_button.isEnabled()
    assert not screen.robot_combo.isEnabled()  # choices are frozen while connecting
    assert screen.cancel_button.isVisible()
    qtbot.waitUntil(lambda: screen.status_label.text() == "Starting the simulation…")
    assert not screen.start_button.isEnabled()
    qtbot.waitUntil(screen.start_button.isEnabled)
    assert screen.status_label.text() == "Connected; first robot state received."
    assert link.worker_thread_ids[0] != threading.get_ident()
    assert link.requests[0].robot == "ur3" and link.requests[0].workspace == tmp_path

    qtbot.mouseClick(screen.start_button, Qt.MouseButton.LeftButton)
    window = controller.main_window
    assert window is not None and window.isVisible()
    assert not screen.isVisible()
    assert window.windowTitle() == "KinTeach — UR3 (CB3) · Simulation (MuJoCo)"
    assert controller.current_window() is window


def test_a_failure_says_why_and_changes_nothing(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink(fail_with="ports 30001-30004 are busy; close the other program using the robot")
    controller = make_controller(link, LaunchOptions(robot="ur10", backend="ur-rtde", host="10.1.2.3", workspace=tmp_path))
    screen = controller.connect_screen
    qtbot.waitUntil(lambda: screen.status_label.text().startswith("Not connected:"))
    assert "ports 30001-30004 are busy" in screen.status_label.text()
    assert (screen.robot_id(), screen.backend_id(), screen.host_edit.text()) == ("ur10", "ur-rtde", "10.1.2.3")
    assert screen.connect_button.isEnabled()
    assert not screen.start_button.isEnabled()
    assert controller.main_window is None


def test_cancel_abandons_the_attempt(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink(delay_s=30)
    controller = make_controller(link, LaunchOptions(robot="panda", backend="sim", workspace=tmp_path))
    screen = controller.connect_screen
    qtbot.waitUntil(screen.cancel_button.isVisible)
    qtbot.mouseClick(screen.cancel_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: "cancelled" in screen.status_label.text())
    assert not screen.start_button.isEnabled()
    assert screen.robot_combo.isEnabled()


def _start_main_window(make_controller, qtbot, tmp_path: Path, link: ThreadedFakeLink) -> AppController:
    controller = make_controller(link, LaunchOptions(robot="ur5e", backend="sim", workspace=tmp_path))
    qtbot.waitUntil(controller.connect_screen.start_button.isEnabled)
    qtbot.mouseClick(controller.connect_screen.start_button, Qt.MouseButton.LeftButton)
    assert controller.main_window is not None
    return controller


def test_escape_stops_the_robot_from_anywhere(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink()
    controller = _start_main_window(make_controller, qtbot, tmp_path, link)
    window = controller.main_window
    field = QLineEdit()
    window.add_screen(field, "Record")
    window.activateWindow()
    field.setFocus()
    qtbot.waitUntil(field.hasFocus)
    qtbot.keyClick(field, Qt.Key.Key_Escape)
    assert link.stops == 1
    assert window.statusBar().currentMessage().startswith("STOP sent at")
    assert window.stop_action.toolTip() == "Stop all robot motion now (Esc; Space while the robot moves)"


@pytest.mark.parametrize("popup", ["drop-down list", "menu"])
def test_escape_stops_the_robot_while_a_popup_has_the_keyboard(make_controller, qtbot, tmp_path: Path, popup) -> None:
    """A shortcut does not fire while a popup grabs the keyboard: Esc only closed the list and the robot kept moving."""
    from PySide6.QtWidgets import QApplication, QComboBox

    link = ThreadedFakeLink()
    controller = _start_main_window(make_controller, qtbot, tmp_path, link)
    window = controller.main_window
    if popup == "menu":
        menu = window.menuBar().actions()[0].menu()
        menu.popup(window.mapToGlobal(window.rect().center()))
    else:
        combo = QComboBox()
        combo.addItems(["a", "b", "c"])
        window.add_screen(combo, "Execute")
        window.tabs.setCurrentWidget(combo)
        combo.showPopup()
    qtbot.waitUntil(lambda: QApplication.activePopupWidget() is not None)
    target = QApplication.focusWidget() if popup != "menu" else QApplication.activePopupWidget()
    qtbot.keyClick(target, Qt.Key.Key_Escape)
    assert link.stops == 1
    qtbot.waitUntil(lambda: QApplication.activePopupWidget() is None)  # and the popup still closes


def test_space_stops_only_while_the_robot_moves(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink()
    controller = _start_main_window(make_controller, qtbot, tmp_path, link)
    window = controller.main_window
    field = QLineEdit()
    window.add_screen(field, "Record")
    field.setFocus()
    qtbot.waitUntil(field.hasFocus)
    qtbot.keyClick(field, Qt.Key.Key_Space)
    assert link.stops == 0 and field.text() == " "  # idle: Space types a space
    window.set_motion_probe(lambda: True)
    qtbot.keyClick(field, Qt.Key.Key_Space)
    assert link.stops == 1 and field.text() == " "  # moving: Space is STOP and nothing else


def test_closing_the_main_window_stops_and_remembers_its_geometry(make_controller, qtbot, tmp_path: Path) -> None:
    link = ThreadedFakeLink()
    controller = _start_main_window(make_controller, qtbot, tmp_path, link)
    controller.main_window.resize(640, 480)
    qtbot.waitUntil(lambda: controller.main_window.width() == 640)
    controller.main_window.close()
    assert link.stops == 1

    again = _start_main_window(make_controller, qtbot, tmp_path, ThreadedFakeLink())
    assert (again.main_window.width(), again.main_window.height()) == (640, 480)


def test_the_real_engine_connects_to_the_simulation(qtbot, tmp_path: Path) -> None:
    from kinteach_gui.ui.app import default_link, start_heartbeat

    engine = default_link()
    controller = AppController(open_settings(), engine, ErrorNotifier())
    qtbot.addWidget(controller.connect_screen)
    heartbeat = start_heartbeat(engine, controller)
    try:
        controller.show_first_screen(LaunchOptions(robot="ur3", backend="sim", workspace=tmp_path))
        screen = controller.connect_screen
        qtbot.waitUntil(screen.start_button.isEnabled, timeout=30000)
        assert screen.status_label.text() == "Connected to UR3 (CB3) · Simulation (MuJoCo); first robot state received."
        # --robot and --backend chose everything: the main window opens without Start (docs/screens.md)
        qtbot.waitUntil(lambda: controller.main_window is not None and controller.main_window.isVisible(), timeout=5000)
        assert not screen.isVisible()
        qtbot.mouseClick(screen.start_button, Qt.MouseButton.LeftButton)  # a late click opens nothing more
        window = controller.main_window
        qtbot.waitUntil(lambda: window.robot_state_label.text().startswith("Robot: idle"), timeout=5000)
        since = engine.event_count
        qtbot.keyClick(window, Qt.Key.Key_Escape)  # STOP reaches the engine
        engine.wait_for_event(lambda e: e.kind is EventKind.AT_REST, 5, since=since)
        window.close()
    finally:
        heartbeat.stop()
        engine.shutdown()
