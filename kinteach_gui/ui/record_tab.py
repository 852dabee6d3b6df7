"""Record tab (docs/screens.md): guide the arm by hand and record it, with live plots and the recordings list."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt, QTimer, Slot
from PySide6.QtGui import QKeySequence, QShortcut
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFileDialog,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QInputDialog,
    QLabel,
    QLineEdit,
    QListWidget,
    QListWidgetItem,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.backends.operator import DEMOS
from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.core.roles import Permission
from kinteach_gui.engine.events import EngineEvent, EventKind
from kinteach_gui.engine.states import EngineState
from kinteach_gui.storage.demonstration import load_demonstration, trim, write_demonstration_csv
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter, write_recording
from kinteach_gui.storage.workspace import EntryKind
from kinteach_gui.ui.access import denied
from kinteach_gui.ui.fields import ERROR_STYLE
from kinteach_gui.ui.live_feed import FeedBatch
from kinteach_gui.ui.plots import AXIS_NAMES, RollingPlot, make_plot
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label
from kinteach_gui.ui.trash_undo import UndoableDelete
from kinteach_gui.ui.worker import Job

DEMO_LABELS = {"pick_place": "Pick and place", "curve": "Curve with loops", "write": "Writing on the table (contact force)",
               "wipe": "Wiping a sprung plate (contact force)"}
RECORD_HOTKEY = "F9"
IMPORT_FILTER = "Demonstrations (*.bag *.mcap *.db3 *.csv);;All files (*)"
LIVE_WINDOW_S = 5.0
TEXT_EVERY = 6  # feed polls per counter update (5 Hz)
LIVE_PATH_SAMPLES = 3000  # the last minute of the TCP path at LIVE_PATH_STRIDE
LIVE_PATH_STRIDE = 10  # every 10th sample: 50 Hz, 1 mm apart at 5 cm/s


class RecordTab(QWidget):
    """Freedrive, start/stop recording (button, F9, optional countdown), the simulated hand and demos."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.engine = session.engine
        self._countdown = 0
        self._countdown_timer = QTimer(self)
        self._countdown_timer.setInterval(1000)
        self._countdown_timer.timeout.connect(self._count_down)
        self._recording_path: Path | None = None
        self._missing = 0
        self._rate_window: list[tuple[float, int]] = []
        self._path: list[np.ndarray] = []
        self.live_plots = True  # off: counters only (the ui_latency bench's baseline)
        self._frame = 0
        self._count_ticks = 0
        self._demo_seed = 0
        self._pending_select: Path | None = None
        self._showing_recording = False  # the plots show the selected recording, not the live robot
        self._preview: Job | None = None
        self._build()
        session.feed.updated.connect(self._on_feed)
        session.events.event.connect(self._on_event)
        session.events.status.connect(self._on_status)
        session.libraryChanged.connect(self.refresh_library)
        session.libraryNote.connect(self.library_message.setText)
        self.refresh_library()
        self._update_controls(self.engine.status)

    # ------------------------------------------------------------- layout
    def _build(self) -> None:
        controls = QVBoxLayout()

        guide = QGroupBox("1 · Guide the arm")
        g = QVBoxLayout(guide)
        self.freedrive_button = QPushButton("Freedrive: off — click to guide the arm by hand")
        self.freedrive_button.setCheckable(True)
        self.freedrive_button.setObjectName("freedriveButton")
        self.freedrive_button.toggled.connect(self._toggle_freedrive)
        g.addWidget(self.freedrive_button)
        if self.session.simulated_operator:
            hint = note_label("Simulated operator: Ctrl+drag the tool in the 3D view, or click the view and use the arrow "
                          "keys and Page Up/Down (1 cm steps). The hand keeps holding where you leave it until you let go.")
            g.addWidget(hint)
            self.release_button = QPushButton("Let go of the tool")
            self.release_button.clicked.connect(self.release_hand)
            g.addWidget(self.release_button)
        controls.addWidget(guide)

        self.record_box = record = QGroupBox("2 · Record")
        form = QFormLayout(record)
        self.name_edit = QLineEdit(self._suggest_name())
        self.name_error = QLabel()
        self.name_error.setStyleSheet(ERROR_STYLE)
        self.name_error.setWordWrap(True)
        self.name_error.hide()
        self.name_edit.textChanged.connect(self._check_name)
        self.name_edit.setToolTip("The recording's name in the workspace: letters, digits, spaces and . , ( ) + - _")
        form.addRow("Name", self.name_edit)
        form.addRow("", self.name_error)
        self.countdown_spin = QSpinBox()
        self.countdown_spin.setRange(0, 10)
        self.countdown_spin.setSuffix(" s")
        self.countdown_spin.setToolTip("Seconds [s], 0 to 10, before recording starts, to get your hands on the robot")
        form.addRow("Countdown", self.countdown_spin)
        self.record_button = QPushButton(f"● Start recording ({RECORD_HOTKEY})")
        self.record_button.setObjectName("recordButton")
        self.record_button.clicked.connect(self.toggle_recording)
        form.addRow(self.record_button)
        self.record_state = note_label("Not recording.", "")
        form.addRow(self.record_state)
        self.counters = QLabel("samples 0 · rate — · dropped 0")
        self.counters.setObjectName("sampleCounters")
        form.addRow(self.counters)
        self.trim_spin = QDoubleSpinBox()
        self.trim_spin.setDecimals(4)
        self.trim_spin.setRange(0.0001, 0.1)
        self.trim_spin.setSingleStep(0.0005)
        self.trim_spin.setValue(self.session.trim_threshold)
        self.trim_spin.setSuffix(" rad")
        self.trim_spin.setToolTip("[rad], 0.0001 to 0.1: samples before any joint moves this far (and after the last "
                                  "such movement) are cut when learning")
        self.trim_spin.valueChanged.connect(self._trim_changed)
        form.addRow("Auto-trim threshold", self.trim_spin)
        self.trim_label = note_label()
        form.addRow(self.trim_label)
        controls.addWidget(record)

        if self.session.simulated_operator:
            self.demo_box = demo = QGroupBox("Try it: a scripted demonstration")
            d = QFormLayout(demo)
            self.demo_combo = QComboBox()
            for name in DEMOS:
                self.demo_combo.addItem(DEMO_LABELS[name], name)
            d.addRow("Demonstration", self.demo_combo)
            self.demo_seconds = QDoubleSpinBox()
            self.demo_seconds.setRange(2.0, 60.0)
            self.demo_seconds.setValue(6.0)
            self.demo_seconds.setSuffix(" s")
            self.demo_seconds.setToolTip("How long the simulated operator demonstrates [s], 2 to 60")
            self.demo_combo.setToolTip("What the simulated operator demonstrates: the hand guides the tool through it")
            d.addRow("Length", self.demo_seconds)
            self.demo_button = QPushButton("Record the scripted demonstration")
            self.demo_button.setObjectName("demoButton")
            self.demo_button.clicked.connect(self.record_demo)
            d.addRow(self.demo_button)
            controls.addWidget(demo)

        library = QGroupBox("Recordings")
        lib = QVBoxLayout(library)
        self.recordings = QListWidget()
        self.recordings.setObjectName("recordingsList")
        self.recordings.currentItemChanged.connect(self._show_selected)
        lib.addWidget(self.recordings)
        row = QHBoxLayout()
        self.rename_button = QPushButton("Rename…")
        self.delete_button = QPushButton("Delete")
        self.undo_button = QPushButton("Undo delete")
        self.import_button = QPushButton("Import…")
        self.export_button = QPushButton("Export CSV…")
        for button, slot in ((self.rename_button, self._rename), (self.delete_button, self.delete_selected),
                             (self.undo_button, self.undo_delete), (self.import_button, self._import),
                             (self.export_button, self._export)):
            button.clicked.connect(slot)
            row.addWidget(button)
        self.trash = UndoableDelete(self.session.workspace, self.undo_button)
        lib.addLayout(row)
        self.library_message = note_label(style="")
        lib.addWidget(self.library_message)
        controls.addWidget(library, 1)


        self.view = SceneView(self.session.model, self.session.scene, hand=self.session.simulated_operator)


        self.session.sceneChanged.connect(lambda: self.view.set_scene(self.session.scene))
        self.view.handMoved.connect(self._hand_moved)
        joints = make_plot("Joint positions — live", "q", "rad", grid=False)
        self.joint_plot = RollingPlot(joints, self.session.model.joint_names)
        forces = make_plot("Force on the tool — live", "force", "N", grid=False)
        self.wrench_plot = RollingPlot(forces, tuple(f"F{a}" for a in AXIS_NAMES))
        torques = make_plot("Torque on the tool — live", "torque", "N·m", grid=False)
        self.torque_plot = RollingPlot(torques, tuple(f"T{a}" for a in AXIS_NAMES))
        self.live_button = QPushButton("Show the live robot")
        self.live_button.clicked.connect(self._show_live)
        self.live_button.hide()
        plots = QWidget()
        column = QVBoxLayout(plots)
        column.setContentsMargins(0, 0, 0, 0)
        column.addWidget(self.live_button, 0, Qt.AlignmentFlag.AlignRight)
        column.addWidget(joints)
        wrench = QWidget()  # force and torque side by side: the 3D view keeps its height
        row = QHBoxLayout(wrench)
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(forces)
        row.addWidget(torques)
        lay_out_tab(self, controls, [self.view, plots, wrench], [420, 200, 160], (340, 460))

        shortcut = QShortcut(QKeySequence(RECORD_HOTKEY), self)
        shortcut.setContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
        shortcut.activated.connect(self.toggle_recording)

    def _suggest_name(self) -> str:
        return time.strftime("demo %Y-%m-%d %H%M%S")

    # ------------------------------------------------------------ actions
    @Slot(bool)
    def _toggle_freedrive(self, enabled: bool) -> None:
        self.engine.set_freedrive(enabled)
        self._toggle_label(enabled)

    def _toggle_label(self, enabled: bool) -> None:
        self.freedrive_button.setText("Freedrive: ON — the arm follows your hand" if enabled
                                      else "Freedrive: off — click to guide the arm by hand")

    @Slot()
    def _check_name(self) -> bool:
        try:
            self.session.workspace.new_recording_path(self.name_edit.text())
        except InputError as exc:
            self.name_error.setText(str(exc))
            self.name_error.show()
            return False
        self.name_error.hide()
        return True

    @Slot()
    def toggle_recording(self) -> None:
        if self.engine.status.recording or self._countdown_timer.isActive():
            self.stop_recording()
        else:
            self.start_recording()

    @property
    def _plots(self) -> tuple[RollingPlot, ...]:
        return self.joint_plot, self.wrench_plot, self.torque_plot

    def _refuse_without_freedrive(self) -> bool:
        """Say so and return True when the arm is not in freedrive: it holds still, so a hand-guided
        recording would not move (one used to be saved like that)."""
        if self.engine.status.state is EngineState.FREEDRIVE:
            return False
        self.record_state.setText("Turn freedrive on first: the arm holds still without it, and the recording "
                                  "would not move. Nothing was recorded.")
        return True

    def _may_record(self) -> bool:
        """Whether this session may record (F9 works where the locked buttons do not); says why not."""
        try:
            self.engine.identity.require(Permission.RECORD)
        except KinTeachError as exc:
            self.record_state.setText(f"Not recorded: {exc}.")
            return False
        return True

    def start_recording(self) -> None:
        if not self._may_record():
            return
        if not self._check_name():
            self.record_state.setText("Choose another name first.")
            return
        if self._refuse_without_freedrive():
            return
        if self.countdown_spin.value() > 0:
            self._countdown = self.countdown_spin.value()
            self.record_state.setText(f"Recording starts in {self._countdown} s…")
            self.record_button.setText(f"■ Cancel ({RECORD_HOTKEY})")
            self._countdown_timer.start()
            return
        self._begin(self._writer(notes="hand-guided"))

    @Slot()
    def _count_down(self) -> None:
        self._countdown -= 1
        if self._countdown > 0:
            self.record_state.setText(f"Recording starts in {self._countdown} s…")
            return
        self._countdown_timer.stop()
        if self._refuse_without_freedrive():  # switched off during the countdown
            self._update_controls(self.engine.status)
            return
        self._begin(self._writer(notes="hand-guided"))

    def _writer(self, notes: str) -> RecordingWriter:
        path = self.session.workspace.new_recording_path(self.name_edit.text())
        model = self.session.model
        scene = self.session.connection.scene
        self._recording_path = path
        return RecordingWriter(path, RecordingInfo(model.id, model.joint_names, self.engine.rate_hz, scene=str(scene or "default"), notes=notes))

    def _begin(self, writer: RecordingWriter) -> None:
        self.engine.start_recording(writer)
        self._start_counters()
        self.record_state.setText(f"Recording to {self._recording_path.name}…")

    def _start_counters(self) -> None:
        self._show_live()
        self._missing = 0
        self._path = []
        for plot in self._plots:
            plot.clear()
            plot.set_window(LIVE_WINDOW_S)

    def stop_recording(self) -> None:
        if self._countdown_timer.isActive():
            self._countdown_timer.stop()
            self.record_state.setText("Countdown cancelled; nothing recorded.")
            self._update_controls(self.engine.status)
            return
        self.engine.stop_recording()

    @Slot()
    def record_demo(self) -> None:
        if not self._may_record():
            return
        if not self._check_name():
            self.record_state.setText("Choose another name first.")
            return
        name = self.demo_combo.currentData()
        writer = self._writer(notes=f"scripted demo {name}")
        self.freedrive_button.blockSignals(True)
        self.freedrive_button.setChecked(True)  # the engine turns freedrive on for the simulated hand
        self.freedrive_button.blockSignals(False)
        self._toggle_label(True)
        self.view.set_hand(None)  # the simulated operator's hand takes over from the one pulled here
        self.engine.run_demo(name, self.demo_seconds.value(), self._demo_seed, writer)
        self._demo_seed += 1  # the next run trembles differently
        self._start_counters()
        self.record_state.setText(f"The simulated operator demonstrates '{DEMO_LABELS[name]}'…")

    @Slot(object)
    def _hand_moved(self, target: np.ndarray) -> None:
        if self.engine.status.state is not EngineState.FREEDRIVE:
            self.record_state.setText("Turn freedrive on first: the arm only follows the hand in freedrive.")
            self.view.set_hand(None)
            return
        self.engine.set_hand(target, on_tool=True)

    @Slot()
    def release_hand(self) -> None:
        self.engine.set_hand(None)
        self.view.set_hand(None)

    @Slot(float)
    def _trim_changed(self, value: float) -> None:
        self.session.set_trim_threshold(value)
        self._show_selected(self.recordings.currentItem())

    # ----------------------------------------------------------- feedback
    @Slot(object)
    def _on_feed(self, batch: FeedBatch) -> None:
        status = batch.status
        self._count(batch)  # counters go on while another tab is in front
        if not self.isVisible() or len(batch.t) == 0:
            return
        if not self.live_plots or (self._showing_recording and not status.recording):
            return
        if self._showing_recording:
            self._show_live()
        self.joint_plot.append(batch.t, batch.q)
        self.wrench_plot.append(batch.t, batch.wrench[:, :3])
        self.torque_plot.append(batch.t, batch.wrench[:, 3:6])
        recording = status.recording
        if recording:
            self._path.append(batch.tcp[::LIVE_PATH_STRIDE])
        # One drawing per poll, in turn: each event-loop pass stays short (the ui_latency bench).
        self._frame = (self._frame + 1) % 3
        if self._frame == 0:
            self.joint_plot.redraw()
        elif self._frame == 1:
            self.wrench_plot.redraw()
            self.torque_plot.redraw()
        else:
            if status.q is not None:
                self.view.set_configuration(status.q)
            if recording and self._path:
                path = np.concatenate(self._path)[-LIVE_PATH_SAMPLES:]
                self._path = [path]
                self.view.set_path("live", path)

    def _count(self, batch: FeedBatch) -> None:
        status = batch.status
        if status.recording:
            self._missing += batch.missing
        now = time.monotonic()
        self._rate_window = [(t, n) for t, n in self._rate_window if now - t < 1.0] + [(now, len(batch.t))]
        self._count_ticks = (self._count_ticks + 1) % TEXT_EVERY
        if self._count_ticks:
            return  # text at 5 Hz: every label change repaints the window
        span = now - self._rate_window[0][0]
        rate = sum(n for _, n in self._rate_window[1:]) / span if span > 0.3 else float("nan")
        rate_text = "—" if not np.isfinite(rate) else f"{rate:.0f} Hz"
        self.counters.setText(f"samples {status.recorded} · rate {rate_text} · dropped {self._missing}")

    @Slot(object)
    def _on_status(self, _status) -> None:
        # The newest snapshot: a status event queued behind the one the app forwarded from its poll is older.
        self._update_controls(self.engine.status)

    def _update_controls(self, status) -> None:
        state, recording = status.state, status.recording
        counting = self._countdown_timer.isActive()
        still = state in (EngineState.IDLE, EngineState.FREEDRIVE)
        self.record_button.setEnabled(still or recording or counting)
        self.record_button.setText(f"■ Stop recording ({RECORD_HOTKEY})" if recording or counting
                                   else f"● Start recording ({RECORD_HOTKEY})")
        self.freedrive_button.setEnabled(still and not recording)
        if still and not recording:  # while recording the button keeps its state
            self.freedrive_button.blockSignals(True)
            self.freedrive_button.setChecked(state is EngineState.FREEDRIVE)
            self.freedrive_button.blockSignals(False)
            self._toggle_label(state is EngineState.FREEDRIVE)
        if hasattr(self, "demo_button"):
            self.demo_button.setEnabled(still and not recording)
        if state is EngineState.FAULT:
            self.record_state.setText("The robot is in a fault: acknowledge it at the top of the window.")

    @Slot(object)
    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is EventKind.RECORDING_ENDED and self._recording_path is not None:
            path, result = self._recording_path, event.recording
            self._recording_path = None
            if result.ok:
                self.record_state.setText(f"Saved {path.name} ({result.samples_written} samples).")
                self.record_state.setStyleSheet("")
            else:
                self.record_state.setText(f"Recording failed: {result.error}. {result.samples_written} samples were "
                                          f"written to {path.name} and are kept.")
                self.record_state.setStyleSheet(ERROR_STYLE)
            self.name_edit.setText(self._suggest_name())
            self._refresh_then_select(path)
        elif event.kind is EventKind.REFUSED and self._recording_path is not None and event.command in ("record", "demo"):
            self.record_state.setText(f"Not recorded: {event.detail}")
            self._recording_path = None

    # ------------------------------------------------------------ library
    @Slot()
    def refresh_library(self) -> None:
        current = self.selected_path()
        self.recordings.blockSignals(True)
        self.recordings.clear()
        for entry in self.session.entries:
            if entry.kind is not EntryKind.RECORDING:
                continue
            item = QListWidgetItem(entry.name if entry.damaged is None else f"⚠ {entry.name} — damaged: {entry.damaged}")
            item.setData(Qt.ItemDataRole.UserRole, str(entry.path))
            if entry.damaged:
                item.setForeground(Qt.GlobalColor.darkRed)
                item.setToolTip(entry.damaged)
            self.recordings.addItem(item)
        self.recordings.blockSignals(False)
        target, self._pending_select = self._pending_select or current, None
        if target is not None:
            self._select(target)

    def _refresh_then_select(self, path: Path) -> None:
        """Rescan the library and select ``path`` once it is listed."""
        self._pending_select = path
        self.session.refresh_library()

    def _select(self, path: Path) -> None:
        for i in range(self.recordings.count()):
            if self.recordings.item(i).data(Qt.ItemDataRole.UserRole) == str(path):
                self.recordings.setCurrentRow(i)
                return

    def selected_path(self) -> Path | None:
        item = self.recordings.currentItem()
        return None if item is None else Path(item.data(Qt.ItemDataRole.UserRole))

    @Slot(object)
    def _show_selected(self, item: QListWidgetItem | None, *_: object) -> None:
        """Plot the chosen recording and say what auto-trim cuts from it (loaded in the background)."""
        if item is None or self.engine.status.recording:
            return
        path = Path(item.data(Qt.ItemDataRole.UserRole))
        joints, threshold = self.session.model.joint_names, self.session.trim_threshold

        def load():
            demo = load_demonstration(path, joints)
            try:
                return demo, trim(demo, threshold), None
            except InputError as exc:
                return demo, None, str(exc)

        self._preview = Job(load, self)
        self._preview.finished.connect(lambda result: self._show_recording(path, *result))
        self._preview.failed.connect(lambda message: self.trim_label.setText(f"{path.name}: {message}"))
        self._preview.start()

    @property
    def busy(self) -> bool:
        return self._preview is not None and self._preview.running

    def _show_recording(self, path: Path, demo, trimmed, problem: str | None) -> None:
        if self.selected_path() != path or self.engine.status.recording:
            return  # another recording was selected meanwhile, or a new one is being recorded
        self._showing_recording = True
        self.live_button.show()
        self.joint_plot.plot.setTitle(f"Joint positions — recording “{path.name}”", color="#34434d", size="10pt")
        self.wrench_plot.plot.setTitle(f"Force on the tool — recording “{path.name}”", color="#34434d", size="10pt")
        self.torque_plot.plot.setTitle(f"Torque on the tool — recording “{path.name}”", color="#34434d", size="10pt")
        wrench = demo.wrench
        for plot, values in ((self.joint_plot, demo.positions), (self.wrench_plot, None if wrench is None else wrench[:, :3]),
                             (self.torque_plot, None if wrench is None else wrench[:, 3:6])):
            plot.clear()
            if values is not None:
                plot.append(demo.times - demo.times[0], values)
            plot.set_window(demo.duration + 0.01, live=False)
            plot.redraw()
        if demo.tcp_pose is not None:
            self.view.set_path("live", demo.tcp_pose[:, :3])
        if trimmed is None:
            self.trim_label.setText(f"{path.name}: {problem}")
        else:
            self.trim_label.setText(f"{path.name}: {demo.duration:.2f} s recorded; learning uses {trimmed.duration:.2f} s "
                                    f"({trimmed.notes[-1]}).")

    @Slot()
    def _show_live(self) -> None:
        """Back from a recording's plots to the live robot."""
        self._showing_recording = False
        self.live_button.hide()
        self.joint_plot.plot.setTitle("Joint positions — live", color="#34434d", size="10pt")
        self.wrench_plot.plot.setTitle("Force on the tool — live", color="#34434d", size="10pt")
        self.torque_plot.plot.setTitle("Torque on the tool — live", color="#34434d", size="10pt")
        for plot in self._plots:
            plot.clear()
            plot.set_window(LIVE_WINDOW_S)
        self.view.set_path("live", None)

    def _rename(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.RECORD)) is not None:
            self.library_message.setText(f"Not done: {why}.")
            return
        path = self.selected_path()
        if path is None:
            self.library_message.setText("Select a recording to rename.")
            return
        name, ok = QInputDialog.getText(self, "Rename recording", "New name:", text=path.stem if path.is_file() else path.name)
        if ok:
            self.rename_selected(name)

    def rename_selected(self, name: str) -> Path | None:
        path = self.selected_path()
        try:
            target = self.session.workspace.rename(path, name)
        except InputError as exc:
            self.library_message.setText(f"Not renamed: {exc}")
            return None
        self.library_message.setText(f"Renamed to {target.name}.")
        self._refresh_then_select(target)
        return target

    @Slot()
    def delete_selected(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.RECORD)) is not None:
            self.library_message.setText(f"Not done: {why}.")
            return
        path = self.selected_path()
        if path is None:
            self.library_message.setText("Select a recording to delete.")
            return
        try:
            self.trash.delete(path)
        except (InputError, OSError) as exc:
            self.library_message.setText(f"Not deleted: {exc}")
            return
        self.library_message.setText(f"Moved {path.name} to the trash. Undo brings it back.")
        if self._showing_recording:  # its plots, under a list that no longer has it
            self._show_live()
        self.trim_label.setText("")
        self.session.refresh_library()

    @Slot()
    def undo_delete(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.RECORD)) is not None:
            self.library_message.setText(f"Not done: {why}.")
            return
        try:
            restored = self.trash.undo()
        except (InputError, OSError) as exc:
            self.library_message.setText(f"Not restored: {exc}")
            return
        if restored is None:
            return
        self.library_message.setText(f"Restored {restored.name}.")
        self._refresh_then_select(restored)

    def _import(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.RECORD)) is not None:
            self.library_message.setText(f"Not done: {why}.")
            return
        name, _ = QFileDialog.getOpenFileName(self, "Import a demonstration", str(Path.home()), IMPORT_FILTER)
        if name:
            self.import_file(Path(name))

    def import_file(self, source: Path) -> Path | None:
        """Bring a bag or CSV in, joints mapped by name to this robot's."""
        model = self.session.model
        try:
            demo = load_demonstration(source, model.joint_names)
            stem = source.name.removesuffix(source.suffix) or source.stem
            target = self.session.workspace.new_recording_path(stem)
            write_recording(demo, target, model.id, notes=f"imported from {source}")
        except InputError as exc:
            self.library_message.setText(f"Not imported: {exc}")
            return None
        notes = f" Notes: {'; '.join(demo.notes)}." if demo.notes else ""
        self.library_message.setText(f"Imported {len(demo.times)} samples as {target.name}.{notes}")
        self._refresh_then_select(target)
        return target

    def _export(self) -> None:
        path = self.selected_path()
        if path is None:
            self.library_message.setText("Select a recording to export.")
            return
        name, _ = QFileDialog.getSaveFileName(self, "Export as CSV", str(Path.home() / f"{path.name}.csv"), "CSV (*.csv)")
        if name:
            self.export_selected(Path(name))

    def export_selected(self, target: Path) -> None:
        path = self.selected_path()
        try:
            if target.exists():
                raise InputError(f"{target} exists; choose a new file name")
            write_demonstration_csv(load_demonstration(path, self.session.model.joint_names), target)
        except InputError as exc:
            self.library_message.setText(f"Not exported: {exc}")
            return
        self.library_message.setText(f"Exported {path.name} to {target}.")
