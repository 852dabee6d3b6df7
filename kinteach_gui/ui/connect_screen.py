"""The connect screen (docs/screens.md): robot model, backend, address, workspace, scene; Connect, Start.

The screen validates every field as it is edited and shows the problem under the field. It
never claims a connection: Start is enabled only after the engine link reports one.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable
from pathlib import Path

from PySide6.QtCore import QSettings, Qt, Signal, Slot
from PySide6.QtGui import QFont, QKeyEvent, QKeySequence
from PySide6.QtWidgets import (
    QComboBox,
    QFileDialog,
    QFormLayout,
    QFrame,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.backends.catalog import BACKEND_IDS, BACKENDS, DEFAULT_BACKEND, backend_choice
from kinteach_gui.backends.hosts import validate_host
from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.engine.connection import ConnectionSettings, check_scene, check_workspace
from kinteach_gui.robot.catalog import ROBOT_IDS, ROBOTS
from kinteach_gui.storage.accounts import AccountBook
from kinteach_gui.storage.locations import default_workspace
from kinteach_gui.ui.fields import INVALID_EDIT_STYLE
from kinteach_gui.ui.icons import app_icon
from kinteach_gui.ui.settings import read_bytes, read_choice, read_str

DEFAULT_ROBOT = "ur5e"
DEFAULT_SCENE_TEXT = "Default: the workspace's cell (Settings tab), else a 1 × 1 m table with a gripper"

ERROR_STYLE = "color: #b3261e;"
STATUS_STYLES = {
    "info": "background: #eef4f8; border: 1px solid #c9dbe6; border-radius: 6px; padding: 8px; color: #1d3b4f;",
    "warn": "background: #fff4e0; border: 1px solid #f2c27b; border-radius: 6px; padding: 8px; color: #6b4200;",
    "error": "background: #fdecea; border: 1px solid #f1aaa4; border-radius: 6px; padding: 8px; color: #8c1d18;",
    "ok": "background: #e7f6ec; border: 1px solid #9fd5b0; border-radius: 6px; padding: 8px; color: #1c5e33;",
}


class ConnectState(enum.Enum):
    """Where the screen is in connecting."""

    EDITING = "editing"
    CONNECTING = "connecting"
    CONNECTED = "connected"


def _error_label() -> QLabel:
    label = QLabel()
    label.setStyleSheet(ERROR_STYLE)
    label.setWordWrap(True)
    label.hide()
    return label


class ConnectScreen(QWidget):
    """Choose what to connect to, connect in the background, then start.

    Parameters
    ----------
    unavailable_reason : callable
        ``backend_id -> str | None``: why a backend cannot be used here, ``None`` if it can.
    """

    connectRequested = Signal(object)  # ConnectionSettings
    cancelRequested = Signal()
    startRequested = Signal(object)  # ConnectionSettings

    def __init__(self, unavailable_reason: Callable[[str], str | None], parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._unavailable_reason = unavailable_reason
        self._state = ConnectState.EDITING
        self._pending_settings: ConnectionSettings | None = None
        self._connected_settings: ConnectionSettings | None = None
        self.setWindowTitle("KinTeach — Connect")
        self.setWindowIcon(app_icon())
        self.setObjectName("connectScreen")
        self._build()
        self._revalidate()

    # ----------------------------------------------------------------- layout
    def _build(self) -> None:
        outer = QVBoxLayout(self)
        outer.setContentsMargins(32, 24, 32, 24)

        card = QFrame()
        card.setObjectName("card")
        card.setMaximumWidth(720)
        layout = QVBoxLayout(card)
        layout.setSpacing(12)

        header = QHBoxLayout()
        logo = QLabel()
        logo.setPixmap(app_icon().pixmap(64, 64))
        header.addWidget(logo)
        titles = QVBoxLayout()
        title = QLabel("KinTeach")
        title_font = QFont(title.font())
        title_font.setPointSizeF(title_font.pointSizeF() * 2.0)
        title_font.setBold(True)
        title.setFont(title_font)
        subtitle = QLabel("Show the robot a motion by hand; KinTeach learns it, checks it and runs it safely.")
        subtitle.setWordWrap(True)
        titles.addWidget(title)
        titles.addWidget(subtitle)
        header.addLayout(titles, 1)
        layout.addLayout(header)

        form = QFormLayout()
        form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.ExpandingFieldsGrow)
        form.setVerticalSpacing(8)

        self.robot_combo = QComboBox()
        for robot in ROBOTS:
            self.robot_combo.addItem(f"{robot.label} — {robot.vendor}", robot.id)
        form.addRow("&Robot model", self.robot_combo)

        self.backend_combo = QComboBox()
        for backend in BACKENDS:
            self.backend_combo.addItem(backend.label, backend.id)
        form.addRow("&Backend", self.backend_combo)

        self.host_edit = QLineEdit()
        self.host_edit.setPlaceholderText("e.g. 192.168.1.10 or ur-cell.local")
        self.host_error = _error_label()
        self._host_row = form.rowCount()
        form.addRow(self._buddy("Robot &address", self.host_edit), self._field(self.host_edit, None, self.host_error))
        self.notice_label = QLabel()
        self.notice_label.setObjectName("backendNotice")
        self.notice_label.setWordWrap(True)
        self.notice_label.setStyleSheet(STATUS_STYLES["warn"])
        self._notice_row = form.rowCount()
        form.addRow("", self.notice_label)

        self.workspace_edit = QLineEdit()
        self.workspace_browse = QPushButton("Browse…")
        self.workspace_error = _error_label()
        form.addRow(
            self._buddy("&Workspace", self.workspace_edit),
            self._field(self.workspace_edit, self.workspace_browse, self.workspace_error),
        )

        self.scene_edit = QLineEdit()
        self.scene_edit.setPlaceholderText(DEFAULT_SCENE_TEXT)
        self.scene_browse = QPushButton("Browse…")
        self.scene_error = _error_label()
        form.addRow(
            self._buddy("Sc&ene", self.scene_edit), self._field(self.scene_edit, self.scene_browse, self.scene_error)
        )
        # Signing in: only on a machine with accounts (storage.accounts); signed out, the simulation runs as a guest.
        self.user_edit = QLineEdit()
        self.user_edit.setPlaceholderText("empty: signed out (the simulation only, with an operator's rights)")
        self.user_edit.setToolTip("Your account on this machine; its role says what you may do (operator, programmer, "
                                  "safety administrator)")
        self.password_edit = QLineEdit()
        self.password_edit.setEchoMode(QLineEdit.EchoMode.Password)
        self.password_edit.setToolTip("Your password (8 characters or more); it is checked against a salted hash and "
                                      "never stored")
        self._user_row = form.rowCount()
        form.addRow(self._buddy("&User", self.user_edit), self.user_edit)
        form.addRow(self._buddy("&Password", self.password_edit), self.password_edit)
        self._form = form
        layout.addLayout(form)
        self._show_sign_in()

        self.status_label = QLabel()
        self.status_label.setObjectName("status")
        self.status_label.setWordWrap(True)
        self.status_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        layout.addWidget(self.status_label)

        buttons = QHBoxLayout()
        self.connect_button = QPushButton("&Connect")
        self.connect_button.setDefault(True)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setShortcut(QKeySequence(Qt.Key.Key_Escape))
        self.start_button = QPushButton("&Start  →")
        for button in (self.connect_button, self.cancel_button, self.start_button):
            button.setMinimumHeight(40)
            button.setMinimumWidth(120)
        buttons.addWidget(self.connect_button)
        buttons.addWidget(self.cancel_button)
        buttons.addStretch(1)
        buttons.addWidget(self.start_button)
        layout.addLayout(buttons)

        outer.addStretch(1)
        row = QHBoxLayout()
        row.addStretch(1)
        row.addWidget(card, 4)
        row.addStretch(1)
        outer.addLayout(row)
        outer.addStretch(1)

        self.backend_combo.currentIndexChanged.connect(self._revalidate)
        self.robot_combo.currentIndexChanged.connect(self._revalidate)
        self.host_edit.textChanged.connect(self._revalidate)
        self.workspace_edit.textChanged.connect(self._revalidate)
        self.scene_edit.textChanged.connect(self._revalidate)
        self.workspace_browse.clicked.connect(self._browse_workspace)
        self.scene_browse.clicked.connect(self._browse_scene)
        self.connect_button.clicked.connect(lambda: self.request_connect())
        self.cancel_button.clicked.connect(self._request_cancel)
        self.start_button.clicked.connect(self._request_start)

    @staticmethod
    def _buddy(text: str, field: QWidget) -> QLabel:
        label = QLabel(text)
        label.setBuddy(field)
        return label

    @staticmethod
    def _field(edit: QLineEdit, browse: QPushButton | None, error: QLabel) -> QWidget:
        """An input with an optional Browse button and its inline error underneath."""
        container = QWidget()
        box = QVBoxLayout(container)
        box.setContentsMargins(0, 0, 0, 0)
        box.setSpacing(2)
        line = QHBoxLayout()
        line.addWidget(edit, 1)
        if browse is not None:
            line.addWidget(browse)
        box.addLayout(line)
        box.addWidget(error)
        return container

    # ------------------------------------------------------------- choices
    def robot_id(self) -> str:
        return self.robot_combo.currentData()

    def backend_id(self) -> str:
        return self.backend_combo.currentData()

    def set_choices(
        self,
        robot: str | None = None,
        backend: str | None = None,
        host: str | None = None,
        workspace: Path | str | None = None,
        scene: Path | str | None = None,
    ) -> None:
        """Fill the fields; ``None`` leaves a field as it is, and so does an unknown id."""
        if robot is not None and (index := self.robot_combo.findData(robot)) >= 0:
            self.robot_combo.setCurrentIndex(index)
        if backend is not None and (index := self.backend_combo.findData(backend)) >= 0:
            self.backend_combo.setCurrentIndex(index)
        if host is not None:
            self.host_edit.setText(host)
        if workspace is not None:
            self.workspace_edit.setText(str(workspace))
        if scene is not None:
            self.scene_edit.setText(str(scene))

    def restore(self, settings: QSettings) -> None:
        """Last choices and geometry; defaults where nothing (or nonsense) was saved."""
        self.set_choices(
            robot=read_choice(settings, "connect/robot", ROBOT_IDS, DEFAULT_ROBOT),
            backend=read_choice(settings, "connect/backend", BACKEND_IDS, DEFAULT_BACKEND),
            host=read_str(settings, "connect/host"),
            workspace=read_str(settings, "connect/workspace") or default_workspace(),
            scene=read_str(settings, "connect/scene"),
        )
        self.user_edit.setText(read_str(settings, "connect/user"))
        geometry = read_bytes(settings, "connect/geometry")
        if geometry is None or not self.restoreGeometry(geometry):
            self.resize(760, 600)

    def save(self, settings: QSettings) -> None:
        settings.setValue("connect/robot", self.robot_id())
        settings.setValue("connect/backend", self.backend_id())
        settings.setValue("connect/host", self.host_edit.text().strip())
        settings.setValue("connect/workspace", self.workspace_edit.text().strip())
        settings.setValue("connect/scene", self.scene_edit.text().strip())
        settings.setValue("connect/user", self.user_edit.text().strip())
        settings.setValue("connect/geometry", self.saveGeometry())

    # ----------------------------------------------------------- validation
    @staticmethod
    def _check(field_error: QLabel, check: Callable[[], object], edit: QLineEdit) -> bool:
        """Show the field's problem under it and mark the field itself; True if it is valid."""
        try:
            check()
        except InputError as exc:
            field_error.setText(str(exc))
            field_error.show()
            edit.setStyleSheet(INVALID_EDIT_STYLE)
            return False
        field_error.hide()
        edit.setStyleSheet("")
        return True

    @Slot()
    def _revalidate(self) -> None:
        backend = backend_choice(self.backend_id())
        self._form.setRowVisible(self._host_row, backend.needs_host)
        self.notice_label.setText(backend.notice)
        self._form.setRowVisible(self._notice_row, bool(backend.notice))
        checks = {
            "robot address": not backend.needs_host or self._check(self.host_error, lambda: validate_host(self.host_edit.text()),
                                                                   self.host_edit),
            "workspace": self._check(self.workspace_error, lambda: check_workspace(self.workspace_edit.text()),
                                     self.workspace_edit),
            "scene": self._check(self.scene_error, lambda: check_scene(self.scene_edit.text()), self.scene_edit),
        }
        wrong = [name for name, ok in checks.items() if not ok]
        fields_ok = not wrong
        reason = self._unavailable_reason(backend.id)
        mismatch = None
        if fields_ok:
            try:
                self.current_settings()
            except InputError as exc:  # a robot this backend cannot drive
                mismatch = str(exc)
        if self._state is ConnectState.EDITING:
            if reason is not None:
                self._set_status("warn", reason)
            elif not fields_ok:
                self._set_status("info", f"Correct the {' and the '.join(wrong)} (marked in red) to connect.")
            elif mismatch is not None:
                self._set_status("warn", mismatch)
            else:
                self._set_status("info", f"Ready to connect to {self.robot_combo.currentText()} via {backend.label}.")
        self._update_buttons(can_connect=fields_ok and reason is None and mismatch is None)

    def _update_buttons(self, can_connect: bool) -> None:
        editing = self._state is ConnectState.EDITING
        for widget in (self.robot_combo, self.backend_combo, self.host_edit, self.workspace_edit,
                       self.workspace_browse, self.scene_edit, self.scene_browse, self.user_edit, self.password_edit):
            widget.setEnabled(editing)
        self.connect_button.setEnabled(editing and can_connect)
        self.cancel_button.setVisible(self._state is ConnectState.CONNECTING)
        self.start_button.setEnabled(self._state is ConnectState.CONNECTED)

    def _set_status(self, kind: str, text: str) -> None:
        self.status_label.setStyleSheet(STATUS_STYLES[kind])
        self.status_label.setProperty("kind", kind)
        self.status_label.setText(text)

    def _show_sign_in(self) -> None:
        """The User and Password rows, on a machine with accounts (or whose accounts file is damaged)."""
        try:
            self._accounts_open = AccountBook().is_open()
        except InputError:  # said when connecting; signing in is needed, not skipped
            self._accounts_open = False
        for row in (self._user_row, self._user_row + 1):
            self._form.setRowVisible(row, not self._accounts_open)

    def _sign_in(self, settings: ConnectionSettings, automatic: bool) -> ConnectionSettings:
        """``settings`` with the identity of the account typed in (`AccessDenied`/`InputError` when it does not
        sign in); signed out (no name, or no password when connecting at start-up): the engine decides (a guest on
        the simulation)."""
        user = self.user_edit.text().strip()
        password = self.password_edit.text()
        self.password_edit.clear()  # never kept after a try
        if self._accounts_open or not user or (automatic and not password):
            return settings
        if not password:
            raise InputError(f"enter the password of {user!r}, or clear the user to connect signed out")
        return dataclasses.replace(settings, identity=AccountBook().verify(user, password))

    def current_settings(self) -> ConnectionSettings:
        """The validated choices; raises `InputError` naming the first problem."""
        return ConnectionSettings(
            robot=self.robot_id(),
            backend=self.backend_id(),
            host=self.host_edit.text(),
            workspace=Path(self.workspace_edit.text().strip()),
            scene=check_scene(self.scene_edit.text()),
        ).validated()

    # ----------------------------------------------------- connection flow
    @Slot()
    def request_connect(self, automatic: bool = False) -> None:
        """Connect with the current choices (the Connect button, or ``automatic``: ``--robot``/``--backend`` at
        start-up, which connects signed out unless a password was given)."""
        if self._state is not ConnectState.EDITING:
            return
        reason = self._unavailable_reason(self.backend_id())
        try:
            settings = self.current_settings()
        except InputError as exc:
            self._set_status("error", f"Cannot connect: {exc}")
            return
        if reason is not None:
            self._set_status("error", f"Cannot connect: {reason}")
            return
        try:
            settings = self._sign_in(settings, automatic)
        except KinTeachError as exc:
            self._set_status("error", f"Not signed in: {exc}")
            self.password_edit.setFocus()
            return
        self._state = ConnectState.CONNECTING
        self._pending_settings = settings
        self._set_status("info", "Connecting…")
        self._revalidate()
        self.connectRequested.emit(settings)

    @Slot(str)
    def show_progress(self, text: str) -> None:
        if self._state is ConnectState.CONNECTING:
            self._set_status("info", text)

    @Slot(str)
    def show_connected(self, summary: str) -> None:
        if self._state is not ConnectState.CONNECTING:
            return
        self._state = ConnectState.CONNECTED
        self._connected_settings = self._pending_settings
        self._set_status("ok", summary)
        self._revalidate()
        self.start_button.setFocus()

    @Slot()
    def _request_cancel(self) -> None:
        """Cancel returns at once; the attempt reports when it has ended (`show_cancelled`)."""
        if self._state is not ConnectState.CONNECTING:
            return
        self._set_status("info", "Cancelling: the attempt ends within a moment…")
        self.cancel_button.setEnabled(False)
        self.cancelRequested.emit()

    @Slot()
    def show_cancelled(self) -> None:
        """The cancelled attempt has ended: every choice is as it was, nothing is connected."""
        self._state = ConnectState.EDITING
        self._connected_settings = None
        self.cancel_button.setEnabled(True)
        self._revalidate()
        self._set_status("info", "Connecting was cancelled; nothing was started. Connect again when ready.")

    @Slot(str)
    def show_failure(self, reason: str) -> None:
        """The attempt failed: say why and leave every choice as it was."""
        self._state = ConnectState.EDITING
        self._connected_settings = None
        self.cancel_button.setEnabled(True)
        self._revalidate()
        self._set_status("error", f"Not connected: {reason}")

    def keyPressEvent(self, event: QKeyEvent) -> None:  # noqa: N802 (Qt's name)
        """Enter presses what comes next: Connect while editing, Start once connected.

        (A default button only works in a dialog; the line edits pass Enter on to here.)
        """
        if event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            for button in (self.start_button, self.connect_button):
                if button.isEnabled() and button.isVisible():
                    button.click()
                    event.accept()
                    return
        super().keyPressEvent(event)

    @Slot()
    def _request_start(self) -> None:
        if self._state is ConnectState.CONNECTED and self._connected_settings is not None:
            self.startRequested.emit(self._connected_settings)

    # -------------------------------------------------------------- browse
    @Slot()
    def _browse_workspace(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Choose the workspace folder", self.workspace_edit.text())
        if folder:
            self.workspace_edit.setText(folder)

    @Slot()
    def _browse_scene(self) -> None:
        start = self.scene_edit.text() or self.workspace_edit.text()
        path, _ = QFileDialog.getOpenFileName(self, "Choose a scene file", start, "Scenes (*.yaml *.yml)")
        if path:
            self.scene_edit.setText(path)
