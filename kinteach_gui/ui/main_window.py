"""The main window: the tab area (Record, Learn, Execute, Refine), an always-visible STOP, a status bar."""

from __future__ import annotations

import time

from collections.abc import Callable

from PySide6.QtCore import QEvent, QObject, QSettings, Qt, Signal, Slot
from PySide6.QtGui import QAction, QCloseEvent, QKeyEvent, QKeySequence
from PySide6.QtWidgets import (
    QApplication,
    QHBoxLayout,
    QLabel,
    QMainWindow,
    QMessageBox,
    QPushButton,
    QTabWidget,
    QToolBar,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.backends.catalog import backend_choice
from kinteach_gui.diagnostics import check_stack, format_stack
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.robot.catalog import robot_choice
from kinteach_gui.ui.icons import app_icon
from kinteach_gui.ui.settings import read_bytes

STOP_STYLE = (
    "QToolButton#stopButton { background: #c62828; color: white; font-weight: bold; font-size: 15pt;"
    " border-radius: 6px; padding: 6px 28px; }"
    "QToolButton#stopButton:pressed { background: #8e0000; }"
)


class StopKeys(QObject):
    """Esc stops the robot from anywhere in the application, and Space does while it moves.

    An application-wide event filter, not a shortcut: a shortcut does not fire while a
    drop-down list, a menu or another popup has the keyboard (Esc would only close the popup,
    and the robot would keep moving). The key still closes the popup after STOP is sent.
    """

    def __init__(self, stop: Callable[[], None], moving: Callable[[], bool], parent: QObject | None = None) -> None:
        super().__init__(parent)
        self._stop = stop
        self._moving = moving

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:  # noqa: N802 (Qt override)
        # Spontaneous: the first delivery of a key press; its propagation to parent widgets is not (one STOP per press).
        if event.type() is not QEvent.Type.KeyPress or not event.spontaneous() or not isinstance(event, QKeyEvent):
            return False
        if event.isAutoRepeat():
            return False
        if event.modifiers() & ~Qt.KeyboardModifier.KeypadModifier:
            return False
        if event.key() == Qt.Key.Key_Escape:
            self._stop()
            return False  # a popup still closes, a dialog still cancels
        if event.key() == Qt.Key.Key_Space and self._moving():
            self._stop()
            return True  # while the robot moves, Space presses nothing else
        return False


class MainWindow(QMainWindow):
    """Holds the workflow tabs for one connected robot.

    ``stopRequested`` is emitted by the STOP action (toolbar button, Esc) from any tab, and
    ``closing`` when the window closes; the application wires both to the engine's stop.
    """

    stopRequested = Signal()
    closing = Signal()
    faultAcknowledged = Signal()

    def __init__(self, connection: ConnectionSettings, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.connection = connection
        robot = robot_choice(connection.robot)
        backend = backend_choice(connection.backend)
        where = f" at {connection.host}" if connection.host else ""
        self.setWindowTitle(f"KinTeach — {robot.label} · {backend.label}{where}")
        self.setWindowIcon(app_icon())
        self.setObjectName("mainWindow")

        self.tabs = QTabWidget()
        self.tabs.setObjectName("workflowTabs")
        self.tabs.setDocumentMode(True)
        self.fault_banner = QWidget()
        self.fault_banner.setObjectName("faultBanner")
        self.fault_banner.setStyleSheet("#faultBanner { background: #b3261e; } QLabel { color: white; font-weight: bold; }")
        banner = QHBoxLayout(self.fault_banner)
        self.fault_text = QLabel("")
        self.fault_text.setWordWrap(True)
        banner.addWidget(self.fault_text, 1)
        self.acknowledge_button = QPushButton("I have checked the robot — acknowledge")
        self.acknowledge_button.setObjectName("acknowledgeFault")
        self.acknowledge_button.clicked.connect(self.faultAcknowledged)
        banner.addWidget(self.acknowledge_button)
        self.fault_banner.hide()
        central = QWidget()
        column = QVBoxLayout(central)
        column.setContentsMargins(0, 0, 0, 0)
        column.setSpacing(0)
        column.addWidget(self.fault_banner)
        column.addWidget(self.tabs, 1)
        self.setCentralWidget(central)

        self.stop_action = QAction("STOP", self)
        self.stop_action.setObjectName("stopAction")
        self.stop_action.setToolTip("Stop all robot motion now (Esc; Space while the robot moves)")
        self.stop_action.triggered.connect(self._on_stop)
        # Esc from any widget, dialog or open popup of the application (see StopKeys).
        self._moving: Callable[[], bool] = lambda: False
        self.stop_keys = StopKeys(self.stop_action.trigger, lambda: self._moving(), self)
        QApplication.instance().installEventFilter(self.stop_keys)

        toolbar = QToolBar("Safety")
        toolbar.setObjectName("safetyToolbar")
        toolbar.setMovable(False)
        toolbar.setFloatable(False)
        toolbar.addAction(self.stop_action)
        toolbar.widgetForAction(self.stop_action).setObjectName("stopButton")
        toolbar.setStyleSheet(STOP_STYLE)
        self.addToolBar(Qt.ToolBarArea.TopToolBarArea, toolbar)

        file_menu = self.menuBar().addMenu("&File")
        quit_action = file_menu.addAction("&Quit")
        quit_action.setShortcut(QKeySequence.StandardKey.Quit)
        quit_action.triggered.connect(self.close)
        help_menu = self.menuBar().addMenu("&Help")
        help_menu.addAction("&About KinTeach").triggered.connect(self.show_about)

        self.connection_label = QLabel(f"{robot.label} · {backend.label}{where}")
        self.robot_state_label = QLabel("No robot state received yet")
        self.safety_label = QLabel("")
        self.safety_label.setObjectName("safetyChecksum")
        self.identity_label = QLabel("")
        self.identity_label.setObjectName("identity")
        for label in (self.robot_state_label, self.safety_label, self.identity_label, self.connection_label):
            label.setStyleSheet("padding: 0 10px; border-left: 1px solid #b8c4cc;")
            self.statusBar().addPermanentWidget(label)
        self.statusBar().showMessage("Connected.", 5000)

    def show_identity(self, identity) -> None:
        """Who the session runs as (`core.roles.Identity`), in the status bar; nothing on a machine without accounts."""
        if identity.kind == "open":
            self.identity_label.hide()
            return
        self.identity_label.setText("Signed out: guest (operator)" if identity.kind == "guest" else
                                    f"Signed in: {identity.name} ({identity.role.label})")
        self.identity_label.setToolTip(identity.describe())
        self.identity_label.show()

    def show_safety(self, checksum: str) -> None:
        """The checksum (sha256, hex) of the safety settings every check runs under now."""
        self.safety_label.setText(f"Safety settings {checksum[:8]}" if checksum else "")
        self.safety_label.setToolTip(
            f"Checksum of the cell's safety settings (scene, clearance, joint margin, speed limit): {checksum}.\n"
            "Every check certifies a plan under these; the Settings tab changes them.")

    def set_motion_probe(self, moving: Callable[[], bool]) -> None:
        """``moving()`` says whether the robot moves now (Space is STOP then)."""
        self._moving = moving

    def show_fault(self, message: str | None) -> None:
        """Show the robot's fault (it stays until the operator acknowledges it), or hide the banner."""
        self.fault_banner.setVisible(message is not None)
        if message is not None:
            self.fault_text.setText(f"The robot stopped: {message}. Nothing moves until you acknowledge.")

    def add_screen(self, widget: QWidget, title: str) -> int:
        """Add a workflow tab; returns its index."""
        return self.tabs.addTab(widget, title)

    @Slot()
    def _on_stop(self) -> None:
        self.statusBar().showMessage(f"STOP sent at {time.strftime('%H:%M:%S')}.")
        self.stopRequested.emit()

    @Slot()
    def show_about(self) -> None:
        box = QMessageBox(self)
        box.setWindowTitle("About KinTeach")
        box.setIconPixmap(app_icon().pixmap(64, 64))
        box.setText("KinTeach — teach collaborative robots by demonstration.")
        box.setInformativeText("Installed components are listed in the details.")
        box.setDetailedText(format_stack(check_stack()))
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.open()

    def restore(self, settings: QSettings) -> None:
        geometry = read_bytes(settings, "main/geometry")
        if geometry is None or not self.restoreGeometry(geometry):
            self.resize(1280, 800)
        state = read_bytes(settings, "main/state")
        if state is not None:
            self.restoreState(state)
        self.restore_tab(settings)

    def restore_tab(self, settings: QSettings) -> None:
        """Back to the tab the user was on last time (once the tabs exist)."""
        tab = settings.value("main/tab", 0)
        if isinstance(tab, (int, str)) and str(tab).isdigit() and int(tab) < self.tabs.count():
            self.tabs.setCurrentIndex(int(tab))

    def save(self, settings: QSettings) -> None:
        settings.setValue("main/geometry", self.saveGeometry())
        settings.setValue("main/state", self.saveState())
        settings.setValue("main/tab", self.tabs.currentIndex())

    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802 (Qt override)
        QApplication.instance().removeEventFilter(self.stop_keys)
        self.closing.emit()
        super().closeEvent(event)
