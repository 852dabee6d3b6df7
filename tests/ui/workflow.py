"""A connected app for GUI tests: the real engine and simulation behind the real main window."""

from __future__ import annotations

import atexit
import functools
import gc
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PySide6.QtCore import QCoreApplication, QEvent, QThreadPool

from kinteach_gui import cli
from kinteach_gui.backends.registry import create_backend
from kinteach_gui.engine.connection import ConnectionSettings
from kinteach_gui.engine.engine import Engine
from kinteach_gui.engine.states import EngineState
from kinteach_gui.ui.app import AppController, start_heartbeat
from kinteach_gui.ui.error_notifier import ErrorNotifier
from kinteach_gui.ui.settings import open_settings


@dataclass
class App:
    controller: AppController
    engine: Engine
    qtbot: object

    @property
    def window(self):
        return self.controller.main_window

    @property
    def record(self):
        return self.controller.record_tab

    @property
    def learn(self):
        return self.controller.learn_tab

    @property
    def execute(self):
        return self.controller.execute_tab

    @property
    def move(self):
        return self.controller.move_tab

    @property
    def library(self):
        return self.controller.library_tab

    @property
    def cell(self):
        return self.controller.cell_tab

    def wait(self, condition, timeout_s: float = 30.0) -> None:
        self.qtbot.waitUntil(condition, timeout=int(timeout_s * 1000))

    def idle_library(self) -> None:
        self.wait(lambda: not self.controller.session.scanning and not self.record.busy)

    def record_demo(self, name: str = "demo", seconds: float = 3.0) -> Path:
        """Record a scripted pick-and-place through the Record tab; returns the recording."""
        self.window.tabs.setCurrentWidget(self.record)
        self.record.name_edit.setText(name)
        self.record.demo_seconds.setValue(seconds)
        self.record.record_demo()
        self.wait(lambda: self.record.selected_path() is not None and self.record.selected_path().name == name,
                  timeout_s=60 + 4 * seconds)
        self.idle_library()
        return self.record.selected_path()

    def import_demo(self, name: str = "demo", seconds: float = 3.0, demo: str = "pick_place") -> Path:
        """The Record tab's scripted pick-and-place (or another scripted ``demo``), recorded unpaced once per
        session and imported as ``name``.

        For tests about what comes after recording: the same demonstration as `record_demo`
        (seed 0) without waiting for it in real time.
        """
        source = Path(tempfile.mkdtemp(prefix="kinteach-demo-")) / name
        shutil.copytree(_scripted_recording(self.engine.model.id, demo, seconds), source)
        try:
            self.window.tabs.setCurrentWidget(self.record)
            path = self.record.import_file(source)
        finally:
            shutil.rmtree(source.parent)
        assert path is not None, self.record.library_message.text()
        self.wait(lambda: self.record.selected_path() == path)
        self.idle_library()
        return path

    def learn_motion(self, recording: Path, name: str = "motion", formulation: str | None = None) -> Path:
        """Learn a DMP (the default joint one, or ``formulation``) from ``recording`` and save it;
        returns the motion file."""
        learn = self.learn
        self.window.tabs.setCurrentWidget(learn)
        self.wait(lambda: learn.recording_combo.findData(str(recording)) >= 0)
        learn.select_recording(recording)
        if formulation is not None:
            learn.formulation_combo.setCurrentIndex(learn.formulation_combo.findData(formulation))
        learn.start_learning()
        self.wait(lambda: learn.result is not None)
        learn.name_edit.setText(name)
        path = learn.save_motion()
        assert path is not None, learn.save_label.text()
        self.wait(lambda: self.execute.motion_combo.findData(str(path)) >= 0)
        return path

    def hold_still(self) -> None:
        """Freedrive off, so the arm holds and a check's start state stays valid: idle, and at rest (an arm let go
        in freedrive may still coast; a loaded machine's check takes long enough for that to count)."""
        self.record.freedrive_button.setChecked(False)
        self.wait(lambda: self.engine.status.state is EngineState.IDLE)
        seen = [self.engine.status.q.copy(), self.engine.status.t]

        def at_rest() -> bool:
            status = self.engine.status
            if status.t < seen[1] + 0.2:  # 0.2 s of the robot's own time between two looks
                return False
            still = float(np.max(np.abs(status.q - seen[0]))) < 1e-3
            seen[:] = [status.q.copy(), status.t]
            return still

        self.wait(at_rest, 20)

    def check(self) -> None:
        self.execute.check()
        self.wait(lambda: not self.execute.busy)


@functools.cache
def _scripted_recording(robot: str, demo: str, seconds: float) -> Path:
    folder = Path(tempfile.mkdtemp(prefix="kinteach-scripted-"))
    _CACHE_FOLDERS.append(folder)
    out = folder / demo
    assert cli.main(["record", "--robot", robot, "--demo", demo, "--out", str(out), "--seconds", str(seconds)]) == 0
    return out


_CACHE_FOLDERS: list[Path] = []
atexit.register(lambda: [shutil.rmtree(f, ignore_errors=True) for f in _CACHE_FOLDERS])


def open_app(qtbot, workspace: Path, robot: str = "ur5e", realtime: bool = True, backend: str = "sim",
             host: str = "", identity=None, scene: Path | None = None) -> App:
    """Connect the engine to the simulation (or a robot) and open the main window with its tabs."""
    engine = Engine(lambda s: create_backend(s, realtime=realtime), require_heartbeat=True)
    controller = AppController(open_settings(), engine, ErrorNotifier())
    heartbeat = start_heartbeat(engine, controller)
    settings = ConnectionSettings(robot, backend, host, workspace=workspace, identity=identity, scene=scene)
    engine.connect(settings)
    controller.open_main_window(settings)
    controller.main_window.resize(1360, 860)
    app = App(controller, engine, qtbot)
    app.heartbeat = heartbeat
    app.idle_library()
    return app


def close_app(app: App) -> None:
    """Close the window, finish background jobs, stop the engine, and free the widgets here.

    The widgets are deleted and collected in the GUI thread: left to the garbage collector,
    a later test could destroy them from a worker thread, which Qt does not allow.
    """
    app.heartbeat.stop()
    QThreadPool.globalInstance().waitForDone(10_000)
    if app.window is not None:
        app.window.close()
    QThreadPool.globalInstance().waitForDone(10_000)  # closing may have started a last scan
    app.engine.shutdown()
    for widget in (app.window, app.controller.connect_screen):
        if widget is not None:
            widget.deleteLater()
    app.controller.deleteLater()
    app.qtbot.wait(10)
    QCoreApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    gc.collect()
