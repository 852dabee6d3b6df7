"""The connect screen (docs/screens.md): defaults, inline validation, availability, persistence."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import QSettings

from kinteach_gui.storage.locations import default_workspace
from kinteach_gui.ui.connect_screen import ConnectScreen
from kinteach_gui.ui.settings import open_settings


def available(_backend: str) -> None:
    return None


@pytest.fixture
def screen(qtbot, tmp_path: Path) -> ConnectScreen:
    widget = ConnectScreen(available)
    qtbot.addWidget(widget)
    widget.set_choices(workspace=tmp_path / "ws")
    widget.show()
    return widget


def test_first_run_defaults(qtbot) -> None:
    widget = ConnectScreen(available)
    qtbot.addWidget(widget)
    widget.restore(open_settings())
    assert widget.backend_id() == "sim"
    assert widget.robot_id() == "ur5e"
    assert Path(widget.workspace_edit.text()) == default_workspace()
    assert widget.scene_edit.text() == ""
    assert widget.connect_button.isEnabled()
    assert not widget.start_button.isEnabled()


def test_every_robot_and_backend_is_offered(screen: ConnectScreen) -> None:
    robots = [screen.robot_combo.itemData(i) for i in range(screen.robot_combo.count())]
    backends = [screen.backend_combo.itemData(i) for i in range(screen.backend_combo.count())]
    assert robots == ["ur3", "ur5", "ur10", "ur5e", "panda"]
    assert backends == ["sim", "ur-rtde"]


def test_address_only_for_real_robots_and_validated_inline(screen: ConnectScreen) -> None:
    assert not screen.host_edit.isVisible()
    screen.set_choices(backend="ur-rtde")
    assert screen.host_edit.isVisible()
    assert not screen.connect_button.isEnabled()  # empty address
    assert "the robot address is empty" in screen.host_error.text()

    screen.host_edit.setText("192.168.1.300")
    assert screen.host_error.isVisible()
    assert "'192.168.1.300' is not a valid IPv4 address" in screen.host_error.text()
    assert not screen.connect_button.isEnabled()
    # The status names the field, and the field itself is marked (it said "the highlighted field" of none).
    assert "Correct the robot address (marked in red)" in screen.status_label.text()
    assert "b3261e" in screen.host_edit.styleSheet() and screen.workspace_edit.styleSheet() == ""

    screen.host_edit.setText("192.168.1.30")
    assert not screen.host_error.isVisible() and screen.host_edit.styleSheet() == ""
    assert screen.connect_button.isEnabled()
    assert screen.current_settings().host == "192.168.1.30"

    screen.set_choices(backend="sim")
    assert screen.current_settings().host == ""  # the simulation has no address


def test_workspace_must_not_be_a_file(screen: ConnectScreen, tmp_path: Path) -> None:
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    screen.workspace_edit.setText(str(a_file))
    assert "is a file; expected a folder" in screen.workspace_error.text()
    assert not screen.connect_button.isEnabled()
    screen.workspace_edit.setText("")
    assert "the workspace folder is empty" in screen.workspace_error.text()
    screen.workspace_edit.setText(str(tmp_path / "new folder"))
    assert not screen.workspace_error.isVisible()
    assert screen.connect_button.isEnabled()


def test_scene_must_be_an_existing_yaml_file(screen: ConnectScreen, tmp_path: Path) -> None:
    screen.scene_edit.setText(str(tmp_path / "cell.txt"))
    assert "is not a YAML file" in screen.scene_error.text()
    screen.scene_edit.setText(str(tmp_path / "cell.yaml"))
    assert "does not exist" in screen.scene_error.text()
    assert not screen.connect_button.isEnabled()
    (tmp_path / "cell.yaml").write_text("obstacles: []\n")
    screen.scene_edit.setText(str(tmp_path / "cell.yaml "))  # picked again, with a stray space
    assert not screen.scene_error.isVisible()
    assert screen.current_settings().scene == tmp_path / "cell.yaml"
    screen.scene_edit.setText("   ")
    assert screen.current_settings().scene is None  # the default scene


def test_an_unavailable_backend_is_said_and_cannot_be_connected(qtbot, tmp_path: Path) -> None:
    reasons = {"ur-rtde": "Universal Robots (RTDE) needs the ur-rtde package; install kinteach[ur]."}
    widget = ConnectScreen(reasons.get)
    qtbot.addWidget(widget)
    widget.set_choices(workspace=tmp_path, backend="ur-rtde", host="10.0.0.2")
    assert not widget.connect_button.isEnabled()
    assert widget.status_label.text() == reasons["ur-rtde"]
    with qtbot.assertNotEmitted(widget.connectRequested):
        widget.request_connect()
    assert widget.status_label.text().startswith("Cannot connect: Universal Robots (RTDE) needs")
    widget.set_choices(backend="sim")
    assert widget.connect_button.isEnabled()


def test_choices_survive_a_restart(qtbot, tmp_path: Path) -> None:
    (tmp_path / "cell.yaml").write_text("obstacles: []\n")
    first = ConnectScreen(available)
    qtbot.addWidget(first)
    first.set_choices("ur10", "ur-rtde", "ur-cell.local", tmp_path / "ws", tmp_path / "cell.yaml")
    first.show()
    first.resize(700, 500)
    qtbot.waitUntil(lambda: first.width() == 700)
    first.save(open_settings())

    second = ConnectScreen(available)
    qtbot.addWidget(second)
    second.restore(open_settings())
    settings = second.current_settings()
    assert (settings.robot, settings.backend, settings.host) == ("ur10", "ur-rtde", "ur-cell.local")
    assert (settings.workspace, settings.scene) == (tmp_path / "ws", tmp_path / "cell.yaml")
    assert (second.width(), second.height()) == (700, 500)


def test_nonsense_in_the_settings_file_falls_back_to_defaults(qtbot, _scratch_settings: Path) -> None:
    raw = QSettings(str(_scratch_settings), QSettings.Format.IniFormat)
    raw.setValue("connect/robot", "ur99")
    raw.setValue("connect/backend", 42)
    raw.setValue("connect/geometry", "not a geometry")
    raw.sync()
    widget = ConnectScreen(available)
    qtbot.addWidget(widget)
    widget.restore(open_settings())
    assert (widget.robot_id(), widget.backend_id()) == ("ur5e", "sim")
    assert (widget.width(), widget.height()) == (760, 600)


def test_enter_connects_then_starts(qtbot, screen: ConnectScreen) -> None:
    """Enter used to do nothing: a default button only works in a dialog."""
    from PySide6.QtCore import Qt

    screen.workspace_edit.setFocus()
    with qtbot.waitSignal(screen.connectRequested, timeout=2000):
        qtbot.keyClick(screen.workspace_edit, Qt.Key.Key_Return)
    screen.show_connected("Connected to the simulated UR5e")
    with qtbot.waitSignal(screen.startRequested, timeout=2000):
        qtbot.keyClick(screen.start_button, Qt.Key.Key_Enter)


def test_every_mnemonic_on_the_screen_is_its_own(screen: ConnectScreen) -> None:
    """Alt+C used to be both "&Connect" and "S&cene"."""
    import re

    from PySide6.QtWidgets import QAbstractButton, QLabel

    texts = [w.text() for w in screen.findChildren(QLabel) + screen.findChildren(QAbstractButton)]
    keys = [m.group(1).lower() for text in texts for m in re.finditer(r"&([^&\s])", text)]
    assert len(keys) >= 6 and len(keys) == len(set(keys)), keys

