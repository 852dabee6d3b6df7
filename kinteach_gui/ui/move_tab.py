"""The Move tab: jog joints and the tool, go home or to a named position, reset the simulated cell.

Every move is slow and certified by the engine's gate before it runs (docs/safety.md, rule 1);
STOP stops it like any motion. A jog button clicked is one step; held longer than `HOLD_MS` it
moves until it is let go (the engine then slows the jog to a halt on its path), as a pendant does.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from PySide6.QtCore import Qt, QTimer, Slot
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.backends.protocol import Capability
from kinteach_gui.core.errors import KinTeachError
from kinteach_gui.core.transforms import rotation_log
from kinteach_gui.engine.approach import APPROACH_SPEED
from kinteach_gui.engine.events import EngineEvent, EventKind, RunOutcome
from kinteach_gui.engine.jogging import AXES, JogFrame
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.storage.positions import HOME, PositionBook
from kinteach_gui.ui.live_feed import FeedBatch
from kinteach_gui.ui.plots import short_name
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label
from kinteach_gui.ui.worker import Job

#: A jog button held this long moves until it is let go; a shorter press is one step [ms].
HOLD_MS = 350
ERROR_STYLE = "color: #b3261e;"
JOINT_STEPS_DEG = (0.5, 1.0, 5.0, 15.0)
TOOL_STEPS_MM = (1.0, 5.0, 10.0, 50.0)  # and the same number of degrees for a turn


class JogButton(QPushButton):
    """A − or + button: ``step()`` on a click, ``hold()`` once held `HOLD_MS`, ``let_go()`` when released then."""

    def __init__(self, text: str, step: Callable[[], None], hold: Callable[[], None], let_go: Callable[[], None]) -> None:
        super().__init__(text)
        self.setAutoDefault(False)
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(HOLD_MS)
        self._held = self._was_held = False
        self._timer.timeout.connect(self._start_hold)
        self.released.connect(self._released)
        self.clicked.connect(self._clicked)
        self._step, self._hold, self._let_go = step, hold, let_go

    def mousePressEvent(self, event) -> None:  # noqa: N802 (Qt override)
        # A real press, not Qt's `pressed` again when the pointer comes back onto the button during a drag
        # (that would count a hold let go as a fresh press, and its click as a step).
        if event.button() == Qt.MouseButton.LeftButton:
            self._held = self._was_held = False
            self._timer.start()
        super().mousePressEvent(event)

    def _start_hold(self) -> None:
        if self.isDown():
            self._held = True
            self._hold()

    def _released(self) -> None:
        # Any end of the press: let go over the button, the pointer dragged off it, the focus lost.
        self._timer.stop()
        if self._held:
            self._held, self._was_held = False, True
            self._let_go()

    def _clicked(self) -> None:
        # Only a press let go over the button (Qt's click); the end of a hold is no extra step.
        if not self._was_held:
            self._step()
        self._was_held = False


class MoveTab(QWidget):
    """Jog, go to positions, reset the simulation; shows the arm live in 3D."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.engine = session.engine
        model = session.model
        self.book = PositionBook(session.workspace.root, model.id, model.dof)
        self._job: Job | None = None
        self._run_id: int | None = None
        self._early: dict[int, object] = {}  # results of runs that ended before their id came back to the tab
        self._release_pending = False
        self._frame = 0
        self._build()
        session.feed.updated.connect(self._on_feed)
        session.events.event.connect(self._on_event)
        session.events.status.connect(lambda _: self._update_buttons())
        self.refresh_positions()

    # -------------------------------------------------------------- layout
    def _build(self) -> None:
        model = self.session.model
        self.jog_buttons: list[JogButton] = []
        controls = QVBoxLayout()

        speed_box = QGroupBox("Speed")
        s = QFormLayout(speed_box)
        self.speed = QDoubleSpinBox()
        self.speed.setObjectName("jogSpeed")
        self.speed.setRange(0.01, APPROACH_SPEED)
        self.speed.setSingleStep(0.01)
        self.speed.setDecimals(2)
        self.speed.setValue(0.1)
        self.speed.setToolTip(f"Fraction of each joint's velocity limit a move may reach (at most "
                              f"{APPROACH_SPEED:g}: moves outside a checked plan are slow); the tool moves at most "
                              "100 mm/s and turns at most 29°/s")
        s.addRow("Jog speed [× velocity limit]", self.speed)
        controls.addWidget(speed_box)

        joints = QGroupBox("1 · Jog joints")
        g = QGridLayout(joints)
        self.joint_step = QComboBox()
        self.joint_step.setObjectName("jointStep")
        for deg in JOINT_STEPS_DEG:
            self.joint_step.addItem(f"{deg:g}°", float(np.radians(deg)))
        self.joint_step.setCurrentIndex(2)
        self.joint_step.setToolTip("How far one click turns the joint; hold the button to keep turning")
        g.addWidget(QLabel("Step"), 0, 0)
        g.addWidget(self.joint_step, 0, 1, 1, 3)
        self.joint_values: list[QLabel] = []
        for j, name in enumerate(model.joint_names):
            value = QLabel("—")
            value.setObjectName(f"jointValue{j}")
            value.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
            value.setMinimumWidth(70)
            minus = self._jog_button("−", f"jogJoint{j}Minus", lambda j=j: self._joint_step(j, -1),
                                     lambda j=j: self._joint_hold(j, -1))
            plus = self._jog_button("+", f"jogJoint{j}Plus", lambda j=j: self._joint_step(j, +1),
                                    lambda j=j: self._joint_hold(j, +1))
            g.addWidget(QLabel(short_name(name)), j + 1, 0)
            g.addWidget(value, j + 1, 1)
            g.addWidget(minus, j + 1, 2)
            g.addWidget(plus, j + 1, 3)
            self.joint_values.append(value)
        controls.addWidget(joints)

        tool = QGroupBox("2 · Jog the tool")
        t = QGridLayout(tool)
        self.frame = QComboBox()
        self.frame.setObjectName("jogFrame")
        self.frame.addItem("Base axes", JogFrame.BASE.value)
        self.frame.addItem("Tool axes", JogFrame.TOOL.value)
        self.frame.setToolTip("Move along the robot base's x, y, z, or along the tool's own; turns are about the tool centre point")
        self.tool_step = QComboBox()
        self.tool_step.setObjectName("toolStep")
        for size in TOOL_STEPS_MM:
            self.tool_step.addItem(f"{size:g} mm / {size:g}°", size)
        self.tool_step.setCurrentIndex(2)
        self.tool_step.setToolTip("How far one click moves (x, y, z) or turns (rx, ry, rz) the tool")
        t.addWidget(QLabel("Frame"), 0, 0)
        t.addWidget(self.frame, 0, 1, 1, 2)
        t.addWidget(QLabel("Step"), 1, 0)
        t.addWidget(self.tool_step, 1, 1, 1, 2)
        for k, axis in enumerate(AXES):
            row, column = 2 + k % 3, 0 if k < 3 else 3
            label = QLabel(axis.upper() if k < 3 else f"R{axis[1]}")
            label.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
            t.addWidget(label, row, column)
            t.addWidget(self._jog_button("−", f"jogTool{axis}Minus", lambda a=axis: self._tool_step(a, -1),
                                         lambda a=axis: self._tool_hold(a, -1)), row, column + 1)
            t.addWidget(self._jog_button("+", f"jogTool{axis}Plus", lambda a=axis: self._tool_step(a, +1),
                                         lambda a=axis: self._tool_hold(a, +1)), row, column + 2)
        self.tcp_label = note_label()
        self.tcp_label.setObjectName("tcpPose")
        t.addWidget(self.tcp_label, 5, 0, 1, 6)
        controls.addWidget(tool)

        places = QGroupBox("3 · Positions")
        p = QVBoxLayout(places)
        row = QHBoxLayout()
        self.positions = QComboBox()
        self.positions.setObjectName("namedPositions")
        self.positions.setToolTip("Home, and the positions saved in this workspace for this robot")
        self.positions.currentIndexChanged.connect(lambda _: self._update_buttons())
        row.addWidget(self.positions, 1)
        self.go_button = QPushButton("&Go there")
        self.go_button.setObjectName("goToPosition")
        self.go_button.setToolTip("A slow joint move to the chosen position, checked first")
        self.go_button.clicked.connect(self.go_to_position)
        row.addWidget(self.go_button)
        self.delete_button = QPushButton("Delete")
        self.delete_button.setObjectName("deletePosition")
        self.delete_button.clicked.connect(self.delete_position)
        row.addWidget(self.delete_button)
        p.addLayout(row)
        save = QHBoxLayout()
        self.position_name = QLineEdit()
        self.position_name.setObjectName("positionName")
        self.position_name.setPlaceholderText("name, e.g. above the tray")
        self.position_name.setToolTip("A name for where the arm stands now: letters, digits, spaces and . , ( ) + - _")
        self.position_name.returnPressed.connect(self.save_position)
        save.addWidget(self.position_name, 1)
        self.save_button = QPushButton("Save where it stands")
        self.save_button.setObjectName("savePosition")
        self.save_button.clicked.connect(self.save_position)
        save.addWidget(self.save_button)
        p.addLayout(save)
        controls.addWidget(places)

        self.reset_button = None
        if Capability.RESET_CELL in self.engine.info.capabilities:
            sim = QGroupBox("4 · Simulation")
            r = QVBoxLayout(sim)
            self.reset_button = QPushButton("Reset the cell (arm at home, at rest)")
            self.reset_button.setObjectName("resetCell")
            self.reset_button.setToolTip("Starts the simulation over: no motion, the arm is simply at home")
            self.reset_button.clicked.connect(self.reset_cell)
            r.addWidget(self.reset_button)
            controls.addWidget(sim)

        self.move_label = note_label(style="")
        self.move_label.setObjectName("moveLabel")
        controls.addWidget(self.move_label)
        controls.addStretch(1)

        self.view = SceneView(model, self.session.scene)

        self.session.sceneChanged.connect(lambda: self.view.set_scene(self.session.scene))
        lay_out_tab(self, controls, [self.view], [600], (360, 470))

    def _jog_button(self, text: str, name: str, step: Callable[[], None], hold: Callable[[], None]) -> JogButton:
        button = JogButton(text, step, hold, self._let_go)
        button.setObjectName(name)
        button.setFixedWidth(44)
        button.setToolTip(f"Click: one step; hold: keep moving until you let go ({HOLD_MS} ms to start)")
        self.jog_buttons.append(button)
        return button

    # ------------------------------------------------------------- actions
    @property
    def busy(self) -> bool:
        """A move is being checked or runs (one at a time)."""
        return (self._job is not None and self._job.running) or self._run_id is not None

    def _joint_step(self, joint: int, sign: int) -> None:
        delta, speed = sign * float(self.joint_step.currentData()), self.speed.value()
        self._start(lambda: self.engine.jog_joint(joint, delta, speed), f"turning {self.session.model.joint_names[joint]}")

    def _joint_hold(self, joint: int, sign: int) -> None:
        speed = self.speed.value()
        self._start(lambda: self.engine.jog_joint_held(joint, sign, speed),
                    f"turning {self.session.model.joint_names[joint]} until you let go", held=True)

    def _tool_step(self, axis: str, sign: int) -> None:
        size = float(self.tool_step.currentData())
        delta = sign * (np.radians(size) if axis.startswith("r") else size / 1000.0)
        frame, speed = JogFrame(self.frame.currentData()), self.speed.value()
        self._start(lambda: self.engine.jog_tool(axis, delta, frame, speed), f"moving the tool along {axis}")

    def _tool_hold(self, axis: str, sign: int) -> None:
        frame, speed = JogFrame(self.frame.currentData()), self.speed.value()
        self._start(lambda: self.engine.jog_tool_held(axis, sign, frame, speed),
                    f"moving the tool along {axis} until you let go", held=True)

    def _let_go(self) -> None:
        if self._run_id is not None:
            self.engine.release(self._run_id)
        else:
            self._release_pending = True  # the held jog is still being checked: release it once it starts

    @Slot()
    def go_to_position(self) -> None:
        name = self.positions.currentData()
        if name is None:
            return
        if name == HOME:
            q = self.session.model.home.copy()
        else:
            try:
                q = np.array(self.book.positions()[name])
            except (KinTeachError, KeyError) as exc:
                self._say(f"Not moved: {exc}", error=True)
                return
        speed = self.speed.value()
        self._start(lambda: self.engine.move_to(q, speed), f"going to {name}")

    @Slot()
    def save_position(self) -> None:
        q = self.engine.status.q
        if q is None:
            self._say("No robot state yet: nothing to save", error=True)
            return
        try:
            name = self.position_name.text()
            self.book.save(name, q)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not saved: {exc}", error=True)
            return
        self.position_name.clear()
        self.refresh_positions(select=name.strip())
        found = self.engine.clearance_at(q, wait_s=0.05)  # None while a check holds the gate: no note then
        clearance = self.engine.gate_options.clearance_m
        tight = ""
        if found is not None and found[1] is not None and found[0] < clearance:
            (gap, pair) = found
            tight = (f" Note: here {pair[0]} and {pair[1]} are {gap * 1000:.1f} mm apart, closer than the "
                     f"{clearance * 1000:g} mm clearance: Go there will refuse it until you move it clear.")
        self._say(f"Saved the position “{name.strip()}”.{tight}", error=bool(tight))

    @Slot()
    def delete_position(self) -> None:
        name = self.positions.currentData()
        if name in (None, HOME):
            return
        try:
            self.book.delete(name)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not deleted: {exc}", error=True)
            return
        self.refresh_positions()
        self._say(f"Deleted the position “{name}”.")

    @Slot()
    def reset_cell(self) -> None:
        try:
            self.engine.reset_cell()
        except KinTeachError as exc:
            self._say(f"Not reset: {exc}", error=True)
            return
        self._say("The simulated cell was reset: the arm is at home, at rest.")

    def refresh_positions(self, select: str | None = None) -> None:
        current = select or self.positions.currentData()
        self.positions.blockSignals(True)
        self.positions.clear()
        self.positions.addItem("Home", HOME)
        try:
            for name in self.book.positions():
                self.positions.addItem(name, name)
        except (KinTeachError, OSError) as exc:
            self._say(f"The saved positions cannot be read: {exc}", error=True)
        index = self.positions.findData(current)
        self.positions.setCurrentIndex(max(index, 0))
        self.positions.blockSignals(False)
        self._update_buttons()

    def _start(self, start: Callable[[], int], what: str, held: bool = False) -> None:
        if self.busy:
            self._say("Wait for the present move to end (or press STOP).", error=True)
            return
        holding = ""
        if self.engine.status.state is EngineState.FREEDRIVE:
            self.engine.set_freedrive(False)  # the arm holds for the move (freedrive is the Record tab's)
            holding = "; freedrive is off now, the arm holds"
        self._release_pending = False
        self._early.clear()
        self._job = Job(start, self)
        self._job.finished.connect(self._started)
        self._job.failed.connect(lambda message: self._say(f"Not moved: {message}", error=True))
        self._job.failed.connect(lambda _: self._update_buttons())
        self._say(f"Checking the move ({what}){holding}…")
        self._what = what
        self._job.start()
        self._update_buttons()

    @Slot(object)
    def _started(self, run_id: int) -> None:
        early = self._early.pop(int(run_id), None)
        self._early.clear()
        if early is not None:  # it ended (refused, stopped) before its id came back from the check
            self._ended(early)
            return
        self._run_id = int(run_id)
        self._say(f"Moving: {self._what}.")
        if self._release_pending:
            self._release_pending = False
            self.engine.release(self._run_id)
        self._update_buttons()

    @Slot(object)
    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is not EventKind.RUN_ENDED:
            return
        if event.run_id == self._run_id:
            self._ended(event.result)
        elif self._run_id is None and self._job is not None and self._job.running and len(self._early) < 16:
            self._early[event.run_id] = event.result  # maybe this jog's, whose id the check has not returned yet

    def _ended(self, result) -> None:
        self._run_id = None
        if result.outcome in (RunOutcome.COMPLETED, RunOutcome.RELEASED):
            self._say(f"Done: {self._what}." if result.completed else f"Stopped where you let go: {self._what}.")
        else:
            self._say(f"The move stopped: {result.reason}.", error=True)
        self._update_buttons()

    def _say(self, text: str, error: bool = False) -> None:
        self.move_label.setText(text)
        self.move_label.setStyleSheet(ERROR_STYLE if error else "")

    def _update_buttons(self) -> None:
        state = self.engine.status.state
        can_move = state in (EngineState.IDLE, EngineState.FREEDRIVE) and not self.busy
        self.go_button.setEnabled(can_move and self.positions.count() > 0)
        self.delete_button.setEnabled(self.positions.currentData() not in (None, HOME))
        if self.reset_button is not None:
            self.reset_button.setEnabled(state is EngineState.IDLE and not self.busy)
        tip = (f"Click: one step; hold: keep moving until you let go ({HOLD_MS} ms to start)" if can_move
               else f"The robot is {state.value}; jogging needs it idle" if not self.busy
               else "A move is running: wait for its end, or press STOP")
        for button in self.jog_buttons:
            if not button.isDown():  # a held button stays enabled, so that letting it go is seen
                button.setEnabled(can_move)
            button.setToolTip(tip)

    # --------------------------------------------------------------- live
    @Slot(object)
    def _on_feed(self, batch: FeedBatch) -> None:
        q = batch.status.q
        if q is None or not self.isVisible():
            return
        self._frame = (self._frame + 1) % 3  # 10 Hz each: the 3D view, the numbers
        if self._frame == 0:
            self.view.set_configuration(q)
        elif self._frame == 1:
            for label, value in zip(self.joint_values, q, strict=True):
                label.setText(f"{np.degrees(value):8.2f}°")
            s = self.session
            world_T_tcp = tcp_poses(s.model, np.asarray(q)[None], s.scene.flange_T_tcp, s.scene.world_T_base)[0]
            x, y, z = world_T_tcp[:3, 3] * 1000
            rx, ry, rz = np.degrees(rotation_log(world_T_tcp[:3, :3]))
            self.tcp_label.setText(f"Tool centre point (world): x {x:.1f}, y {y:.1f}, z {z:.1f} mm; "
                                   f"rotation vector {rx:.1f}, {ry:.1f}, {rz:.1f}°")
