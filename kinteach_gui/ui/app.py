"""Start the desktop application: one QApplication, the connect screen, then the main window."""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass
from pathlib import Path

from pyqtgraph.util.garbage_collector import GarbageCollector
from PySide6.QtCore import (
    QCoreApplication,
    QObject,
    QSettings,
    Qt,
    QThreadPool,
    QTimer,
    Slot,
)
from PySide6.QtWidgets import QApplication, QWidget

from kinteach_gui import __version__
from kinteach_gui.backends.registry import create_backend, unavailable_reason
from kinteach_gui.core.logs import configure_logging
from kinteach_gui.core.roles import Permission
from kinteach_gui.diagnostics import check_stack, format_stack
from kinteach_gui.engine.connection import ConnectionSettings, EngineLink
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.locations import log_dir
from kinteach_gui.ui.access import AccessLock
from kinteach_gui.ui.cell_tab import CellTab
from kinteach_gui.ui.connect_screen import ConnectScreen
from kinteach_gui.ui.engine_adapter import QtConnectionListener
from kinteach_gui.ui.error_notifier import ErrorNotifier
from kinteach_gui.ui.execute_tab import ExecuteTab
from kinteach_gui.ui.icons import app_icon
from kinteach_gui.ui.learn_tab import LearnTab
from kinteach_gui.ui.library_tab import LibraryTab
from kinteach_gui.ui.main_window import MainWindow
from kinteach_gui.ui.move_tab import MoveTab
from kinteach_gui.ui.qt_messages import route_qt_messages_to_log
from kinteach_gui.ui.record_tab import RecordTab
from kinteach_gui.ui.refine_tab import RefineTab
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.settings import open_settings

log = logging.getLogger(__name__)

NO_BACKEND_REASON = (
    "No robot backend is part of this KinTeach installation yet, so there is nothing to connect to. "
    "Install a KinTeach version that includes the simulation or a robot adapter."
)


@dataclass(frozen=True, slots=True)
class LaunchOptions:
    """The ``kinteach`` command line. ``None`` means "not given"."""

    robot: str | None = None
    backend: str | None = None
    host: str | None = None
    workspace: Path | None = None
    scene: Path | None = None
    smoke_seconds: float | None = None
    screenshot: Path | None = None


class AppController(QObject):
    """Leads from the connect screen to the main window and wires both to the engine link.

    Parameters
    ----------
    link : EngineLink or None
        The engine; ``None`` when this installation has no robot backend, in which case the
        connect screen says so and offers nothing to connect to.
    """

    def __init__(self, settings: QSettings, link: EngineLink | None, notifier: ErrorNotifier) -> None:
        super().__init__()
        self._settings = settings
        self._link = link
        self._notifier = notifier
        self._listener = QtConnectionListener()
        self.connect_screen = ConnectScreen(self._unavailable_reason)
        self.main_window: MainWindow | None = None
        self.session: Session | None = None
        self._status_ticks = 0
        self._shown_state = None
        self._shown_safety = None

        self.connect_screen.connectRequested.connect(self._connect)
        self.connect_screen.cancelRequested.connect(self._cancel)
        self.connect_screen.startRequested.connect(self.open_main_window)
        self._listener.progress.connect(self.connect_screen.show_progress)
        self._listener.succeeded.connect(self.connect_screen.show_connected)
        self._listener.failed.connect(self.connect_screen.show_failure)
        self._listener.cancelled.connect(self.connect_screen.show_cancelled)
        self._listener.succeeded.connect(self._connected)
        self._start_when_connected = False

    def _unavailable_reason(self, backend_id: str) -> str | None:
        if self._link is None:
            return NO_BACKEND_REASON
        return self._link.unavailable_reason(backend_id)

    def show_first_screen(self, options: LaunchOptions) -> None:
        """The connect screen with the last choices, overridden by the command line.

        With both ``--robot`` and ``--backend`` given it connects straight away and opens the
        main window once connected; a failure leaves the user on the connect screen with the reason.
        """
        screen = self.connect_screen
        screen.restore(self._settings)
        screen.set_choices(options.robot, options.backend, options.host, options.workspace, options.scene)
        screen.show()
        self._notifier.set_parent_window(screen)
        if options.robot is not None and options.backend is not None:
            self._start_when_connected = True  # the command line chose everything: on to the main window
            screen.request_connect(automatic=True)

    def current_window(self) -> QWidget:
        """The window the user is looking at."""
        if self.main_window is not None and self.main_window.isVisible():
            return self.main_window
        return self.connect_screen

    @Slot(object)
    def _connect(self, settings: ConnectionSettings) -> None:
        self.connect_screen.save(self._settings)
        if self._link is None:  # the screen only asks when a backend is available
            self.connect_screen.show_failure(NO_BACKEND_REASON)
            return
        self._link.start_connect(settings, self._listener)

    @Slot(str)
    def _connected(self, _summary: str) -> None:
        if self._start_when_connected:
            self._start_when_connected = False
            QTimer.singleShot(0, self.connect_screen.start_button.click)  # after the screen shows the success

    @Slot()
    def _cancel(self) -> None:
        if self._link is not None:
            self._link.cancel_connect()

    @Slot(object)
    def open_main_window(self, settings: ConnectionSettings) -> None:
        """The main window with the workflow tabs, for a connected engine (the connect screen hides)."""
        if self.main_window is not None and self.main_window.isVisible():
            return  # already open for this connection
        self.connect_screen.save(self._settings)
        window = MainWindow(settings)
        window.restore(self._settings)
        window.stopRequested.connect(self._stop)
        window.closing.connect(self._main_window_closing)
        self.main_window = window
        self._notifier.set_parent_window(window)
        if hasattr(self._link, "samples_since"):  # a real engine: the workflow tabs
            self._open_session(window, settings)
        window.show()
        self.connect_screen.hide()

    def _open_session(self, window: MainWindow, settings: ConnectionSettings) -> None:
        session = Session(self._link, settings, window)
        self.session = session
        window.set_motion_probe(lambda: self._link.status.state is EngineState.EXECUTING)
        self.record_tab = RecordTab(session)
        self.learn_tab = LearnTab(session)
        self.execute_tab = ExecuteTab(session)
        self.refine_tab = RefineTab(session)
        self.move_tab = MoveTab(session)
        self.library_tab = LibraryTab(session)
        self.cell_tab = CellTab(session)
        window.add_screen(self.record_tab, "1 · Record")
        window.add_screen(self.learn_tab, "2 · Learn")
        window.add_screen(self.execute_tab, "3 · Execute")
        window.add_screen(self.refine_tab, "4 · Refine")
        window.add_screen(self.move_tab, "Move")
        window.add_screen(self.library_tab, "Motions")
        window.add_screen(self.cell_tab, "Settings")
        # "Demonstrate this part again": the robot goes to the part's start; the person records it in the Record tab.
        self.learn_tab.redemonstrateRequested.connect(lambda _: window.tabs.setCurrentWidget(self.record_tab))
        identity = self._link.identity
        window.show_identity(identity)
        self.access_locks = [
            AccessLock(identity, Permission.RECORD, self.record_tab,
                       [self.record_tab.record_box, getattr(self.record_tab, "demo_box", None), self.record_tab.rename_button,
                        self.record_tab.delete_button, self.record_tab.undo_button, self.record_tab.import_button]),
            AccessLock(identity, Permission.LEARN, self.learn_tab, [self.learn_tab.learn_box, self.learn_tab.save_box]),
            AccessLock(identity, Permission.LEARN, self.library_tab,
                       [self.library_tab.rename_button, self.library_tab.delete_button, self.library_tab.undo_button,
                        self.library_tab.import_button, self.library_tab.approve_button]),  # approving: the same roles
            AccessLock(identity, Permission.SAFETY, self.cell_tab,
                       [self.cell_tab.limits_box, self.cell_tab.scene_box, self.cell_tab.apply_button]),
        ]
        window.restore_tab(self._settings)
        self.execute_tab.restore_state(self._settings)
        window.faultAcknowledged.connect(self._link.reset_fault)
        session.feed.updated.connect(self._show_status)
        session.events.status.connect(self._show_fault)
        session.feed.start()
        session.refresh_library()
        self._show_fault()

    @Slot(object)
    def _show_status(self, batch) -> None:
        """The engine's state in the status bar (polled: the engine thread never touches widgets)."""
        if self.main_window is None:
            return
        status = batch.status
        if status.safety != self._shown_safety:
            self._shown_safety = status.safety
            self.main_window.show_safety(status.safety)
        self._status_ticks = (self._status_ticks + 1) % TEXT_EVERY
        changed = status.state is not self._shown_state
        if self._status_ticks and not changed and bool(status.faults) != self.main_window.fault_banner.isHidden():
            return  # text at a few hertz (every label change repaints the window), a new state at once
        self._shown_state = status.state
        text = f"Robot: {status.state.value}, t = {status.t:.1f} s"
        if status.faults:
            text += f" — FAULT: {'; '.join(status.faults)}"
        self.main_window.robot_state_label.setText(text)
        if bool(status.faults) == self.main_window.fault_banner.isHidden():  # isHidden: a hidden window shows no banner
            # The poll saw the fault before the engine's status event came through the queue: every listener hears
            # it now, so the banner and the controls a fault locks change together, in this turn of the event loop.
            self.session.events.status.emit(status)

    @Slot(object)
    def _show_fault(self, _status=None) -> None:
        # The newest snapshot, not the signal's: a queued older status must not hide a fault the poll has shown.
        if self.main_window is not None:
            status = self._link.status
            self.main_window.show_fault("; ".join(status.faults) if status.faults else None)

    @Slot()
    def _stop(self) -> None:
        if self._link is not None:
            self._link.stop()

    @Slot()
    def _main_window_closing(self) -> None:
        self._stop()
        if self.session is not None:
            self.session.close()
        QThreadPool.globalInstance().waitForDone(10_000)  # learning/checking jobs finish before the engine goes
        if self.main_window is not None:
            self.main_window.save(self._settings)
        if self.session is not None:
            self.execute_tab.save_state(self._settings)
        self._settings.sync()

    def save(self) -> None:
        """Persist the last choices and window geometry."""
        if self.main_window is not None and self.main_window.isVisible():
            self.main_window.save(self._settings)
            if self.session is not None:
                self.execute_tab.save_state(self._settings)
        elif self.main_window is None:
            self.connect_screen.save(self._settings)
        self._settings.sync()


HEARTBEAT_MS = 50
TEXT_EVERY = 6  # feed polls per status-bar update (30 Hz / 6 = 5 Hz)


def start_heartbeat(engine: object, parent: QObject) -> QTimer:
    """Tell the engine every 50 ms that the GUI is alive; a frozen GUI then stops the robot (docs/safety.md, rule 3)."""
    timer = QTimer(parent)
    beat = getattr(engine, "heartbeat", None)
    if beat is not None:
        timer.timeout.connect(beat)
        timer.start(HEARTBEAT_MS)
    return timer


def share_opengl_contexts() -> None:
    """Before the QApplication exists: let every 3D view use one OpenGL context.

    pyqtgraph compiles its shaders once per process, so a second view with a context of its
    own draws nothing (pyqtgraph issues #1822, #2618, #3455); the Record, Learn and Execute
    tabs each have a view.
    """
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)


def create_application() -> QApplication:
    """The QApplication, created once per process."""
    app = QApplication.instance()
    if app is None:
        route_qt_messages_to_log()
        share_opengl_contexts()
        app = QApplication(sys.argv[:1])
    app.setApplicationName("KinTeach")
    app.setOrganizationName("KinTeach")
    app.setApplicationVersion(__version__)
    app.setDesktopFileName("kinteach")
    app.setWindowIcon(app_icon())
    if getattr(app, "kinteach_gc", None) is None:
        # Python's cyclic GC runs in whichever thread allocates; collecting a Qt wrapper in the engine's or the
        # recorder's thread destroys a QObject off the GUI thread, which can deadlock (seen: the recorder thread
        # waiting for the GIL inside ~QObject while the GUI thread waited for Qt's mutex). Collect on a GUI timer.
        app.kinteach_gc = GarbageCollector(interval=0.5)
    return app


def take_screenshot(widget: QWidget, path: Path) -> None:
    """Save what ``widget`` shows as a PNG; raises `OSError` when nothing could be written."""
    image = widget.grab()
    path.parent.mkdir(parents=True, exist_ok=True)
    if image.isNull() or not image.save(str(path), "PNG"):
        raise OSError(f"could not write the screenshot {path} (is the folder writable?)")


def default_link() -> Engine:
    """The engine the application drives: real-time simulation or a real robot."""
    return Engine(lambda settings: create_backend(settings, realtime=True), require_heartbeat=True,
                  availability=unavailable_reason)


def run(options: LaunchOptions, link: EngineLink | None = None) -> int:
    """Run the application until the last window closes; returns the exit code."""
    configure_logging(log_dir())
    stack_ok = True
    if options.smoke_seconds is not None:
        components = check_stack(models=True)
        print(format_stack(components), flush=True)
        stack_ok = all(c.ok for c in components)

    app = create_application()
    notifier = ErrorNotifier()
    notifier.install()
    engine = default_link() if link is None else link
    controller = AppController(open_settings(), engine, notifier)
    app.aboutToQuit.connect(controller.save)
    heartbeat = start_heartbeat(engine, app)
    try:
        controller.show_first_screen(options)
        if options.smoke_seconds is not None:
            QTimer.singleShot(int(options.smoke_seconds * 1000), lambda: _finish_smoke(app, controller, options, stack_ok))
        return app.exec()
    finally:
        heartbeat.stop()
        shutdown = getattr(engine, "shutdown", None)
        if shutdown is not None:
            shutdown()
        notifier.uninstall()


def _finish_smoke(app: QApplication, controller: AppController, options: LaunchOptions, stack_ok: bool) -> None:
    code = 0 if stack_ok else 1
    if not stack_ok:
        print("kinteach --smoke: some components are missing (see above)", file=sys.stderr, flush=True)
    if options.screenshot is not None:
        try:
            take_screenshot(controller.current_window(), options.screenshot)
            print(f"screenshot: {options.screenshot}", flush=True)
        except OSError as exc:
            print(f"kinteach --smoke: {exc}", file=sys.stderr, flush=True)
            code = 1
    app.exit(code)
