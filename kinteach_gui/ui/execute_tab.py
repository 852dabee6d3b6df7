"""Execute tab: plan a motion for a start and goal, check it, and run exactly what was checked."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QSettings, Qt, Slot
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QProgressBar,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.core.plan import JointPlan
from kinteach_gui.core.roles import Permission
from kinteach_gui.core.transforms import matrices_to_poses
from kinteach_gui.engine.engine import START_TOLERANCE
from kinteach_gui.engine.events import ContactMode, EngineEvent, EventKind, RunKind, RunResult
from kinteach_gui.engine.gate import PRESSING_LIMITS, Verdict
from kinteach_gui.engine.hybrid import MIN_SOFT_STIFFNESS, HybridSettings, SoftAxisSettings
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.validation import ValidationReport
from kinteach_gui.storage.motion_file import MotionFile, load_motion
from kinteach_gui.teaching.planning import ON_PATH_RAD, PathOutOfReach, PlanRequest, joints_for_pose, plan_timed
from kinteach_gui.teaching.primitives import primitive_from_motion
from kinteach_gui.ui.fields import ERROR_STYLE, CheckedField, format_vector, number_parser, vector_parser
from kinteach_gui.ui.live_feed import FeedBatch
from kinteach_gui.ui.plots import RollingPlot, make_plot, pen
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.settings import read_str
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label, refill_combo, select_data
from kinteach_gui.ui.worker import Job

JOINTS, POSE = "joints", "pose"
PASS_STYLE = "background: #e5f4e7; color: #1b5e20; border: 1px solid #7cb684; border-radius: 4px; padding: 6px;"
FAIL_STYLE = "background: #fdecea; color: #8e1b10; border: 1px solid #e39a92; border-radius: 4px; padding: 6px;"
NEUTRAL_STYLE = "background: #eef1f4; color: #34434d; border: 1px solid #c8d0d6; border-radius: 4px; padding: 6px;"
FIRST_RUN_SPEED = 0.5
CONTACT_WORDS = {ContactMode.AIR: "in the air", ContactMode.APPROACH: "looking for the surface",
                 ContactMode.CONTACT: "pressing"}


@dataclass(frozen=True, eq=False)
class CheckedPlan:
    """A plan, the gate's verdict on it and the robot joints [rad] when it was checked."""

    plan: JointPlan
    verdict: Verdict
    q_at_check: np.ndarray
    notes: tuple[str, ...] = ()

    @property
    def report(self) -> ValidationReport:
        return self.verdict.report


class TargetField(QWidget):
    """A start or goal: joints [rad] or a TCP pose (x, y, z [m], qw, qx, qy, qz), with "take from robot"."""

    def __init__(self, label: str, tab: ExecuteTab) -> None:
        super().__init__()
        self.label = label
        self.tab = tab
        self.mode = QComboBox()
        self.mode.addItem("Joints [rad]", JOINTS)
        self.mode.addItem("TCP pose: x, y, z [m], qw, qx, qy, qz", POSE)
        self.field = CheckedField(lambda text: text)
        self.take = QPushButton("Take from robot")
        self.take.setToolTip(f"Use the robot's current position as the {label}")
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        row = QHBoxLayout()
        row.addWidget(self.mode, 1)
        row.addWidget(self.take)
        layout.addLayout(row)
        layout.addWidget(self.field)
        self.mode.setToolTip(f"Give the {label} as joint positions, or as a tool pose (solved by inverse kinematics)")
        self.mode.currentIndexChanged.connect(self._mode_changed)
        self.take.clicked.connect(self.take_from_robot)
        self._set_parser()

    def _set_parser(self) -> None:
        model = self.tab.session.model
        if self.mode.currentData() == JOINTS:
            self.field.set_parser(vector_parser(self.label, model.dof, model.lower, model.upper, model.joint_names))
        else:
            self.field.set_parser(_pose_parser(self.label))

    @Slot()
    def _mode_changed(self) -> None:
        """Convert what is shown to the other representation when it is valid."""
        previous = JOINTS if self.mode.currentData() == POSE else POSE
        text = self.field.text()
        try:
            if previous == JOINTS:
                q = vector_parser(self.label, self.tab.session.model.dof)(text)
                text = format_vector(self.tab.pose_of(q))
            else:
                text = format_vector(self.tab.joints_of(_pose_parser(self.label)(text)))
        except KinTeachError:
            pass
        self._set_parser()
        self.field.setText(text)

    def set_joints(self, q: np.ndarray) -> None:
        self.field.setText(format_vector(q if self.mode.currentData() == JOINTS else self.tab.pose_of(q)))

    @Slot()
    def take_from_robot(self) -> None:
        q = self.tab.engine.status.q
        if q is None:
            self.field.error.setText("No robot state yet.")
            self.field.error.show()
            return
        self.set_joints(q)

    def joints(self) -> np.ndarray:
        """Joint positions (n_joints,) [rad]; raises `InputError` with what is wrong."""
        value = self.field.value()
        return value if self.mode.currentData() == JOINTS else self.tab.joints_of(value)

    def pose(self) -> np.ndarray:
        """TCP pose (7,); raises `InputError`."""
        value = self.field.value()
        return value if self.mode.currentData() == POSE else self.tab.pose_of(value)


def _pose_parser(label: str):
    parse = vector_parser(label, 7)

    def pose(text: str) -> np.ndarray:
        values = parse(text)
        norm = float(np.linalg.norm(values[3:]))
        if norm < 1e-6:
            raise InputError(f"{label}: the quaternion qw, qx, qy, qz is zero; a rotation needs a unit quaternion")
        values[3:] /= norm
        return values

    return pose


class ExecuteTab(QWidget):
    """Choose a motion, start/goal, τ, speed and direction; Check; Execute only what passed."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.engine = session.engine
        self.motion: MotionFile | None = None
        self.checked: CheckedPlan | None = None
        self._job: Job | None = None
        self._executing = False
        self._runs_in_flight: set[int] = set()  # run ids of the motion handed to the engine (approach, plan)
        self._freedrive_stopped = False  # Execute turned freedrive off (said if the run is then refused)
        self._run_speed = FIRST_RUN_SPEED  # the speed the running motion was handed over with
        self._pressing_how = ""  # how the running motion holds its contact, in words
        self._running: tuple[str, bool] | None = None  # the motion handed over, and whether reversed
        # Where a forward run stopped part-way: (motion, share of its samples done, robot joints [rad]);
        # a Reverse then retraces from that pass of the path (`PlanRequest.retrace_progress`).
        self._stopped_at: tuple[str, float, np.ndarray] | None = None
        self._restore: dict[str, str] | None = None  # the last session's choices, until the library has the motion
        self._frame = 0
        self._runs: set[str] = set()  # motions run at least once this session (later runs may go faster)
        self._build()
        session.libraryChanged.connect(self.refresh_motions)
        session.feed.updated.connect(self._on_feed)
        session.events.event.connect(self._on_event)
        session.events.status.connect(self._on_status)
        self.refresh_motions()

    # -------------------------------------------------------------- layout
    def _build(self) -> None:
        controls = QVBoxLayout()
        what = QGroupBox("1 · Motion")
        w = QFormLayout(what)
        self.motion_combo = QComboBox()
        self.motion_combo.setObjectName("executeMotion")
        self.motion_combo.currentIndexChanged.connect(self._motion_changed)
        self.motion_combo.setToolTip("A motion of the library (name · version · formulation), learned in the Learn tab")
        w.addRow("Motion", self.motion_combo)
        self.motion_label = note_label()
        w.addRow(self.motion_label)
        controls.addWidget(what)

        where = QGroupBox("2 · Start, goal and timing")
        f = QFormLayout(where)
        self.start = TargetField("start", self)
        self.goal = TargetField("goal", self)
        f.addRow("Start", self.start)
        f.addRow("Goal", self.goal)
        self.tau = CheckedField(number_parser("τ", 0.1, 600, blank=None), "", "the demonstration's duration")
        self.tau.edit.setToolTip("The plan's time constant [s], 0.1 to 600: the motion arrives about then; "
                                 "blank: the demonstration's own duration")
        self.start.field.edit.setToolTip("Where the motion starts: joint positions [rad], or a TCP pose "
                                         "(x, y, z [m] in the world, then the unit quaternion qw, qx, qy, qz)")
        self.goal.field.edit.setToolTip("Where the motion ends: joint positions [rad], or a TCP pose "
                                        "(x, y, z [m] in the world, then the unit quaternion qw, qx, qy, qz)")
        f.addRow("τ (duration) [s]", self.tau)
        self.speed = QDoubleSpinBox()
        self.speed.setRange(0.05, 1.0)
        self.speed.setSingleStep(0.05)
        self.speed.setValue(FIRST_RUN_SPEED)
        self.speed.setObjectName("executeSpeed")
        self.speed.setToolTip("Fraction of the planned speed; a new motion runs at 0.5 first. While the motion "
                              "runs, a change slows or speeds it at once, on the same path (never faster than "
                              "the checked timing)")
        f.addRow("Speed scale", self.speed)
        self.reverse = QCheckBox("Reverse: run backwards along the same path (retract)")
        f.addRow(self.reverse)
        self.ik_seed = QComboBox()
        self.ik_seed.setObjectName("ikSeed")
        self.ik_seed.addItem("As demonstrated (its first joints)", "demo")
        self.ik_seed.addItem("As the robot stands now", "robot")
        self.ik_seed.setToolTip("A Cartesian motion is turned into joints by inverse kinematics, starting here; "
                                "a pose can often be reached with the elbow or wrist the other way")
        self.ik_seed_label = QLabel("Arm posture")
        f.addRow(self.ik_seed_label, self.ik_seed)
        self.ik_seed.hide()  # for Cartesian motions only
        self.ik_seed_label.hide()
        controls.addWidget(where)
        self.ik_seed.currentIndexChanged.connect(lambda _: self.invalidate("the arm posture changed", edited=True))
        for field in (self.start.field, self.goal.field, self.tau):
            field.changed.connect(lambda: self.invalidate("an input changed", edited=True))
        for box in (self.start.mode, self.goal.mode):
            box.currentIndexChanged.connect(lambda _: self.invalidate("an input changed", edited=True))
        self.speed.valueChanged.connect(self._speed_changed)  # not part of the check: any speed ≤ 1 keeps it valid
        self.reverse.toggled.connect(lambda _: self.invalidate("the direction changed", edited=True))

        check = QGroupBox("3 · Check, then execute")
        c = QVBoxLayout(check)
        self.check_button = QPushButton("Check")
        self.check_button.setObjectName("checkButton")
        self.check_button.clicked.connect(self.check)
        c.addWidget(self.check_button)
        self.verdict = note_label("Not checked.", NEUTRAL_STYLE)
        self.verdict.setObjectName("checkVerdict")
        c.addWidget(self.verdict)
        self.slower_button = QPushButton("Use the slower timing")
        self.slower_button.hide()
        self.slower_button.clicked.connect(self._use_slower)
        c.addWidget(self.slower_button)
        self.fit_button = QPushButton("Use the goal that stays within reach")
        self.fit_button.setObjectName("fitGoalButton")
        self.fit_button.hide()
        self.fit_button.clicked.connect(self._use_fitting)
        c.addWidget(self.fit_button)
        self._fitting: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        self.pressing_box = QWidget()  # for a motion that presses
        p = QFormLayout(self.pressing_box)
        p.setContentsMargins(0, 0, 0, 0)
        self.pressing = QComboBox()
        self.pressing.setObjectName("pressingMode")
        self.pressing.addItem("Force control", "force")
        self.pressing.addItem("Soft axis (no force loop)", "soft")
        self.pressing.setToolTip("How the tool holds its contact. Force control: a force loop on the tool axis "
                                 "keeps the taught force wherever the surface is. Soft axis: a soft spring along the "
                                 "tool axis presses with the taught force on the taught surface; a surface higher or "
                                 "lower changes it by the spring's stiffness times the difference (no force loop)")
        p.addRow("Contact", self.pressing)
        self.soft_stiffness = QDoubleSpinBox()
        self.soft_stiffness.setObjectName("softStiffness")
        self.soft_stiffness.setRange(MIN_SOFT_STIFFNESS, 10000.0)
        self.soft_stiffness.setDecimals(0)
        self.soft_stiffness.setSingleStep(50.0)
        self.soft_stiffness.setValue(SoftAxisSettings().stiffness[2])
        self.soft_stiffness.setSuffix(" N/m")
        self.soft_stiffness.setToolTip(f"The soft axis's stiffness along the tool [N/m], {MIN_SOFT_STIFFNESS:g} to 10000: each millimetre "
                                       "the surface is higher than taught presses this much harder, per metre")
        self.soft_stiffness_label = QLabel("Soft axis stiffness")
        p.addRow(self.soft_stiffness_label, self.soft_stiffness)
        self.pressing.currentIndexChanged.connect(lambda _: self._show_pressing())
        self.pressing_box.hide()
        c.addWidget(self.pressing_box)
        self.execute_button = QPushButton("Execute")
        self.execute_button.setObjectName("executeButton")
        self.execute_button.setEnabled(False)
        self.execute_button.clicked.connect(self.execute)
        c.addWidget(self.execute_button)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setFormat("%p %")
        c.addWidget(self.progress)
        self.run_label = note_label(style="")
        self.run_label.setObjectName("runLabel")
        c.addWidget(self.run_label)
        controls.addWidget(check)
        controls.addStretch(1)

        self.plan_plot = make_plot("Planned joints", "q", "rad")
        self.violation_line = pg.InfiniteLine(angle=90, pen=pg.mkPen((200, 20, 20), width=2), label="violation",
                                              labelOpts={"color": (200, 20, 20), "position": 0.1})
        self.violation_line.hide()
        self.track_widget = make_plot("Commanded (dashed) vs measured (solid)", "q", "rad", grid=False)
        names = self.session.model.joint_names
        self.measured = RollingPlot(self.track_widget, names, window_s=15)
        self.commanded = RollingPlot(self.track_widget, tuple("" for _ in names), window_s=15, rate_hz=40, legend=False)
        for i, curve in enumerate(self.commanded.curves):
            curve.setPen(pen(i, dashed=True, width=2.2))
        self.force_widget = make_plot("Contact force along the tool axis: planned (dotted), commanded (dashed), "
                                      "measured (solid)", "force", "N", grid=False)
        self.force_live = RollingPlot(self.force_widget, ("planned", "commanded", "measured"), window_s=15, rate_hz=40)
        planned, commanded, measured = self.force_live.curves
        planned.setPen(pg.mkPen((110, 120, 130), width=2, style=Qt.PenStyle.DotLine))
        commanded.setPen(pen(1, dashed=True, width=2))
        measured.setPen(pen(2, width=2))
        self.force_widget.hide()  # for a motion that presses
        self.view = SceneView(self.session.model, self.session.scene)
        self._planned_under = ""  # the safety checksum in force when the last check was planned
        self.session.sceneChanged.connect(self._cell_changed)
        lay_out_tab(self, controls, [self.view, self.plan_plot, self.track_widget, self.force_widget], [330, 180, 180, 210],
                    (360, 470))

    # ---------------------------------------------------------- conversions
    def pose_of(self, q: np.ndarray) -> np.ndarray:
        s = self.session
        return matrices_to_poses(tcp_poses(s.model, np.asarray(q)[None], s.scene.flange_T_tcp, s.scene.world_T_base))[0]

    def joints_of(self, pose: np.ndarray) -> np.ndarray:
        seed = self.engine.status.q if self.engine.status.q is not None else self.session.model.home
        return joints_for_pose(self.session.model, self.session.scene, pose, seed)

    # ------------------------------------------------------- session state
    def save_state(self, settings: QSettings) -> None:
        """Remember the motion and what was typed for it (start, goal, τ, direction) for the next session."""
        settings.setValue("execute/motion", str(self.motion_combo.currentData() or ""))
        for key, target in (("start", self.start), ("goal", self.goal)):
            settings.setValue(f"execute/{key}_mode", str(target.mode.currentData()))
            settings.setValue(f"execute/{key}", target.field.text())
        settings.setValue("execute/tau", self.tau.text())
        settings.setValue("execute/reverse", "1" if self.reverse.isChecked() else "0")

    def restore_state(self, settings: QSettings) -> None:
        """What `save_state` kept, applied once the saved motion is in the library (a motion gone since is
        simply not chosen). The speed is not restored: a new session runs each motion at 0.5 first."""
        self._restore = {key: read_str(settings, f"execute/{key}") for key in
                         ("motion", "start_mode", "start", "goal_mode", "goal", "tau", "reverse")}
        self.refresh_motions()

    def _apply_restore(self) -> None:
        saved, self._restore = self._restore, None
        if not saved or not saved["motion"] or self.motion_combo.findData(saved["motion"]) < 0:
            return
        self.motion_combo.setCurrentIndex(self.motion_combo.findData(saved["motion"]))  # fills the motion's own values
        if self.motion is None:
            return
        for key, target in (("start", self.start), ("goal", self.goal)):
            if saved[f"{key}_mode"] in (JOINTS, POSE) and saved[key]:
                target.mode.blockSignals(True)
                target.mode.setCurrentIndex(target.mode.findData(saved[f"{key}_mode"]))
                target.mode.blockSignals(False)
                target._set_parser()
                target.field.setText(saved[key])  # shown as typed; a value no longer valid is marked on the field
        self.tau.setText(saved["tau"])
        self.reverse.setChecked(saved["reverse"] == "1")
        self.invalidate("restored from the last session", edited=True)

    # -------------------------------------------------------------- motions
    @Slot()
    def refresh_motions(self) -> None:
        # An operator runs approved versions only (as they are: a version changed after its approval is not).
        any_version = self.engine.identity.may(Permission.RUN_UNAPPROVED)
        motions = self.session.motion_choices(lambda e: any_version or e.summary.get("approved") is not None)
        if refill_combo(self.motion_combo, motions):
            self._motion_changed()
        if self._restore is not None and motions:
            self._apply_restore()
        self._update_buttons()

    def select_motion(self, path: Path) -> None:
        select_data(self.motion_combo, str(path), f"the motion {path}")

    @Slot()
    def _motion_changed(self) -> None:
        path = self.motion_combo.currentData()
        self.motion = None
        if path is not None:
            try:
                self.motion = load_motion(path)
            except InputError as exc:
                self.motion_label.setText(f"Cannot use this motion: {exc}")
        if self.motion is not None:
            m = self.motion
            self.motion_label.setText(f"{m.formulation} motion from {Path(m.source_path).name or 'unknown'}, "
                                      f"{m.duration:.2f} s, created {m.created}.")
            cartesian = m.formulation == "cartesian"
            ends = (m.joint_start, m.joint_goal)
            if cartesian:
                primitive = primitive_from_motion(m)
                ends = (primitive.start_pose_, primitive.goal_pose_)
            self.ik_seed.setVisible(cartesian)
            self.ik_seed_label.setVisible(cartesian)
            has_demo_joints = m.start_joints is not None and len(m.start_joints) == self.session.model.dof
            self.ik_seed.model().item(0).setEnabled(has_demo_joints)
            self.ik_seed.blockSignals(True)
            self.ik_seed.setCurrentIndex(0 if has_demo_joints else 1)
            self.ik_seed.blockSignals(False)
            for target, value in zip((self.start, self.goal), ends, strict=True):
                target.mode.blockSignals(True)
                target.mode.setCurrentIndex(1 if cartesian else 0)
                target.mode.blockSignals(False)
                target._set_parser()
                target.field.setText(format_vector(value))
            self.speed.setValue(1.0 if str(path) in self._runs else FIRST_RUN_SPEED)
        self.invalidate("another motion is selected", edited=True)

    # ---------------------------------------------------------------- check
    def request(self) -> PlanRequest:
        """The plan request from the fields; raises `InputError` naming the field."""
        if self.motion is None:
            raise InputError("choose a motion first (learn one in the Learn tab)")
        cartesian = self.motion.formulation == "cartesian"
        start = self.start.pose() if cartesian else self.start.joints()
        goal = self.goal.pose() if cartesian else self.goal.joints()
        seed = None
        if cartesian and self.ik_seed.currentData() == "robot":
            if self.engine.status.q is None and self.ik_seed.model().item(0).isEnabled():
                raise InputError("the robot's joints are not known yet: connect, or take the arm posture from the "
                                 "demonstration")
            # A motion without its demonstration's joints and no robot yet: IK from the home (the plan says so).
            seed = None if self.engine.status.q is None else self.engine.status.q.copy()
        retrace_from = None
        names = self.session.model.joint_names
        if (self.reverse.isChecked() and self.motion.formulation == "reversible" and self.engine.status.q is not None
                and set(self.motion.joint_names) == set(names)):
            # Back out from where the robot stands when it is on the path (stopped part-way);
            # from anywhere else the planner retraces from the end (the approach goes there).
            retrace_from = self.engine.status.q[[names.index(n) for n in self.motion.joint_names]]
        progress = None
        if retrace_from is not None and self._stopped_at is not None:
            motion, share, where = self._stopped_at
            if motion == str(self.motion_combo.currentData()) and np.max(np.abs(self.engine.status.q - where)) <= ON_PATH_RAD:
                progress = share
        return PlanRequest(start=start, goal=goal, tau=self.tau.value(), reverse=self.reverse.isChecked(), ik_seed=seed,
                           retrace_from=retrace_from, end_when_off_path=True, retrace_progress=progress)

    @Slot()
    def check(self) -> None:
        self.invalidate("checking again")
        # The last run's result belongs to the last plan: a red "Not executed" under a new green
        # verdict, or "Last run completed" under a failed one, read as this plan's.
        self.run_label.setText("")
        self.run_label.setStyleSheet("")
        self.progress.setValue(0)
        try:
            request = self.request()
        except KinTeachError as exc:
            self._show_verdict(False, f"Not checked: {exc}")
            return
        motion, session, engine = self.motion, self.session, self.engine
        q_now = None if engine.status.q is None else engine.status.q.copy()
        # Planned in this scene (its tool): a check whose certificate came from settings applied meanwhile is void.
        scene, _, self._planned_under = engine.cell

        def work() -> CheckedPlan | PathOutOfReach:
            try:
                planned = plan_timed(motion, request, session.model, scene)
            except PathOutOfReach as exc:
                return exc  # drawn, not just said
            # the gate brings it into the robot's order
            # A plan that presses is checked as a compliant motion, with its declared contact.
            limits = PRESSING_LIMITS if planned.plan.force is not None else None
            return CheckedPlan(planned.plan, engine.validate(planned.plan, limits=limits), q_now, planned.notes)

        self._job = Job(work, self)
        self._job.finished.connect(self._checked)
        self._job.failed.connect(lambda message: self._show_verdict(False, f"Not checked: {message}"))
        self._job.failed.connect(lambda _: self._update_buttons())
        self.verdict.setText("Checking: planning and validating every sample and between samples…")
        self.verdict.setStyleSheet(NEUTRAL_STYLE)
        self._job.start()
        self._update_buttons()

    @property
    def busy(self) -> bool:
        return self._job is not None and self._job.running

    @Slot(object)
    def _checked(self, result: CheckedPlan | PathOutOfReach) -> None:
        if isinstance(result, PathOutOfReach):
            self._out_of_reach(result)
            return
        self.checked = result
        report, plan = result.report, result.plan
        self._plot_plan(plan)
        s = self.session
        path_points = matrices_to_poses(tcp_poses(s.model, plan.in_order(s.model.joint_names).positions,
                                                  s.scene.flange_T_tcp, s.scene.world_T_base))[:, :3]
        self.view.set_path("plan", path_points)
        notes = "".join(f"\nNote: {note[0].upper()}{note[1:]}." for note in result.notes)
        if report.ok:
            pair = " – ".join(report.min_clearance_pair) if report.min_clearance_pair else "—"
            text = (f"✔ Safe: {len(plan.times)} samples over {plan.duration:.2f} s, limits kept, no collision at any "
                    f"sample or between samples. Closest approach at least {report.min_clearance_m * 1000:.1f} mm ({pair}). "
                    f"Safety settings {report.certificate.safety_sha256[:8]}.")
            offset = self._start_offset(plan)
            if offset > START_TOLERANCE:
                text += (f"\nThe robot is {offset:.3f} rad from the start: Execute first moves there slowly "
                         "(that move is checked too), then runs the motion.")
            self._show_verdict(True, text + notes)
            self.view.set_markers(None)
            self.view.set_configuration(plan.in_order(s.model.joint_names).positions[-1])
        else:
            v = report.first_violation
            where = f" at ({v.point[0]:.3f}, {v.point[1]:.3f}, {v.point[2]:.3f}) m" if v.point else ""
            kind = v.kind.value.replace("_", " ")
            self._show_verdict(False, f"✘ Not safe ({kind}): {v.message}{where}. Execute stays disabled; change the "
                                      f"goal, start or τ and check again.{notes}")
            self.violation_line.setPos(v.time)
            self.violation_line.show()
            positions = plan.in_order(s.model.joint_names).positions
            self.view.set_configuration(positions[min(v.sample, len(positions) - 1)])
            self.view.set_markers(np.array([v.point]) if v.point else path_points[min(v.sample, len(path_points) - 1)][None])
            if report.time_scale > 1.0:
                self.slower_button.setText(f"Use the slower timing (τ × {report.time_scale:.2f})")
                self.slower_button.show()
        self._update_buttons()

    def _out_of_reach(self, problem: PathOutOfReach) -> None:
        """Draw the path with its out-of-reach part, say so, and offer the shift that stays within reach."""
        self.plan_plot.clear()
        self.view.set_path("plan", problem.poses[:, :3])
        self.view.set_path("unreachable", problem.poses[problem.first: problem.last + 1, :3])
        self.view.set_markers(None)
        self._show_verdict(False, f"✘ Not checked: {problem}")
        self._fitting = (problem.fitting_start, problem.fitting_goal)
        moved = [name for name, value in (("start", problem.fitting_start), ("goal", problem.fitting_goal)) if value is not None]
        self.fit_button.setText(f"Use the {' and '.join(moved) or 'goal'} that stay{'s' if len(moved) < 2 else ''} within reach")
        self.fit_button.setVisible(bool(moved))
        self._update_buttons()

    def _use_fitting(self) -> None:
        start, goal = self._fitting
        for target, value in ((self.start, start), (self.goal, goal)):
            if value is not None:
                target.field.setText(format_vector(value))
        self.check()

    def _plot_plan(self, plan: JointPlan) -> None:
        self.plan_plot.clear()
        positions = plan.in_order(self.session.model.joint_names).positions
        for i, name in enumerate(self.session.model.joint_names):
            self.plan_plot.plot(plan.times, positions[:, i], pen=pen(i), name=name)
        self.plan_plot.addItem(self.violation_line)
        self.violation_line.hide()
        self.force_widget.setVisible(plan.force is not None)
        self.pressing_box.setVisible(plan.force is not None)
        self._show_pressing()
        if plan.force is not None:  # the mode along the plan: shaded where it presses
            wanted = np.concatenate([[0], (plan.force > HybridSettings().wanted_n).astype(int), [0]])
            edges = np.flatnonzero(np.diff(wanted))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                region = pg.LinearRegionItem((plan.times[a], plan.times[b - 1]), movable=False,
                                             brush=pg.mkBrush(40, 120, 200, 40))
                region.setToolTip(f"pressing: up to {plan.force[a:b].max():.1f} N along the tool axis")
                self.plan_plot.addItem(region)

    def _show_pressing(self) -> None:
        soft = self.pressing.currentData() == "soft"
        self.soft_stiffness.setVisible(soft)
        self.soft_stiffness_label.setVisible(soft)

    def pressing_settings(self) -> HybridSettings | SoftAxisSettings | None:
        """How a plan that presses holds its contact, as chosen (None: the default force control)."""
        if self.pressing.currentData() != "soft":
            return None
        stiffness = list(SoftAxisSettings().stiffness)
        stiffness[2] = self.soft_stiffness.value()
        return SoftAxisSettings(stiffness=tuple(stiffness))

    def _use_slower(self) -> None:
        if self.checked is None:
            return
        self.tau.setText(f"{self.checked.plan.duration * self.checked.report.time_scale * 1.02:.3f}")
        self.check()

    def _show_verdict(self, ok: bool, text: str) -> None:
        self.verdict.setText(text)
        self.verdict.setStyleSheet(PASS_STYLE if ok else FAIL_STYLE)

    def _start_offset(self, plan: JointPlan) -> float:
        q = self.engine.status.q
        if q is None:
            return float("inf")
        return float(np.max(np.abs(plan.in_order(self.session.model.joint_names).positions[0] - q)))

    def _cell_changed(self) -> None:
        self.view.set_scene(self.session.scene)
        self.invalidate("the cell's safety settings changed")

    def invalidate(self, why: str, edited: bool = False) -> None:
        """What was checked is no longer what would run. ``edited``: the inputs changed, so the plan
        drawn is another motion's (after STOP, a fault or a run it stays on screen)."""
        if self.checked is not None:
            self.checked = None
            self.verdict.setText(f"Check again: {why} since the last check.")
            self.verdict.setStyleSheet(NEUTRAL_STYLE)
            self.view.set_markers(None)
            self.violation_line.hide()
        if edited:  # the drawn plan is not what these inputs plan any more
            self.view.set_path("plan", None)
            self.plan_plot.clear()
        self.slower_button.hide()
        self.fit_button.hide()
        self.view.set_path("unreachable", None)
        self._update_buttons()

    @property
    def can_execute(self) -> bool:
        return self.execute_button.isEnabled()

    def _update_buttons(self) -> None:
        state = self.engine.status.state
        idle = state in (EngineState.IDLE, EngineState.FREEDRIVE)
        # What defines the plan is fixed while it is checked or runs: an edit then would change nothing
        # that moves (the running plan is the certified one) and only ask for another check.
        locked = self.busy or self._executing
        for widget in (self.motion_combo, self.start, self.goal, self.tau, self.reverse, self.ik_seed, self.pressing_box):
            widget.setEnabled(not locked)
        self.check_button.setEnabled(self.motion is not None and not self.busy and not self._executing)
        passed = self.checked is not None and self.checked.verdict.ok
        if passed and self.checked.verdict.certified.epoch != self.engine.epoch:
            self.invalidate("STOP was pressed")
            return
        checked_under = self.checked.verdict.certified.certificate.safety_sha256 if passed else ""
        if passed and (checked_under != self.engine.status.safety or checked_under != self._planned_under):
            self.invalidate("the cell's safety settings changed")  # a check that ended after they changed
            return
        self.execute_button.setEnabled(passed and idle and not self._executing)
        if passed:
            offset = self._start_offset(self.checked.plan)
            self.execute_button.setText("Move to the start, then execute" if offset > START_TOLERANCE else "Execute")
        else:
            self.execute_button.setText("Execute")
        if not passed:
            self.execute_button.setToolTip("Check the plan first: only a plan that passed the check can run")
        elif not idle:
            self.execute_button.setToolTip(f"The robot is {state.value}; it must be idle")
        else:
            self.execute_button.setToolTip("")

    # -------------------------------------------------------------- execute
    @Slot()
    def execute(self) -> None:
        """Hand the checked plan to the engine, whose gate validates it again (off the GUI thread)."""
        if self.checked is None or not self.checked.verdict.ok or self.busy:
            return
        plan, certified, speed = self.checked.plan, self.checked.verdict.certified, self.speed.value()
        pressing = self.pressing_settings() if plan.force is not None else None
        self._pressing_how = "on a soft axis" if isinstance(pressing, SoftAxisSettings) else "with force control"
        engine = self.engine
        approach_needed = self._start_offset(plan) > START_TOLERANCE
        self._run_speed = speed
        self._freedrive_stopped = engine.status.state is EngineState.FREEDRIVE
        if self._freedrive_stopped:
            engine.set_freedrive(False)

        def start() -> tuple[str, set[int]]:
            if approach_needed:
                ticket = engine.move_to_start(certified, speed=speed, hybrid=pressing)
                return (f"Moving to the start ({ticket.approach.duration:.1f} s, checked), then executing…",
                        {ticket.approach_id, ticket.plan_id})
            if certified.plan.force is not None:  # pressing as taught: a force loop, or a soft axis
                return (f"Executing (pressing as taught, {self._pressing_how})…",
                        {engine.execute_compliant(certified, speed=speed, hybrid=pressing)})
            return "Executing…", {engine.execute(certified, speed=speed)}

        self._job = Job(start, self)
        self._job.finished.connect(self._started)
        self._job.failed.connect(self._refused)
        self._executing = True
        self.run_label.setText("Handing the plan to the robot (the engine checks it once more)…")
        self.run_label.setStyleSheet("")
        self._runs.add(str(self.motion_combo.currentData()))
        self._running = (str(self.motion_combo.currentData()), self.reverse.isChecked())
        self.measured.clear()
        self.commanded.clear()
        self.force_live.clear()
        self._job.start()
        self._update_buttons()

    @Slot(object)
    def _started(self, started: tuple[str, set[int]]) -> None:
        text, runs = started
        self._runs_in_flight |= runs
        self.run_label.setText(text)
        if self.speed.value() != self._run_speed:  # changed while the engine was checking the plan
            self._speed_changed(self.speed.value())

    @Slot(float)
    def _speed_changed(self, speed: float) -> None:
        """During a run: a live override of the running motion (and of the plan after its approach)."""
        if not self._executing:
            return
        for run_id in tuple(self._runs_in_flight):
            self.engine.set_speed(run_id, float(speed))

    @Slot(str)
    def _refused(self, message: str) -> None:
        self._executing = False
        if self._freedrive_stopped:
            message += ". Freedrive was turned off for the run and stays off: the arm holds (jog it clear in the Move tab)"
        self.run_label.setText(f"Not executed: {message}")
        self.run_label.setStyleSheet(ERROR_STYLE)
        self.invalidate("the engine refused the plan")

    @Slot(object)
    def _on_feed(self, batch: FeedBatch) -> None:
        status = batch.status
        if self.checked is not None and not self._executing and status.q is not None and self.checked.q_at_check is not None:
            if np.max(np.abs(status.q - self.checked.q_at_check)) > START_TOLERANCE:
                why = "the robot moved"
                if status.state is EngineState.FREEDRIVE:
                    why += " (freedrive is on: turn it off in the Record tab so the arm holds still)"
                self.invalidate(why)
        if not self.isVisible():
            return
        if self._executing and len(batch.t):
            self.measured.append(batch.t, batch.q)
            if status.commanded is not None:
                self.commanded.append(np.array([status.t]), status.commanded[None])
            if status.contact is not None:
                c = status.contact
                self.force_live.append(np.array([status.t]), np.array([[c.wanted, c.commanded, c.measured]]))
        # One drawing per poll, in turn (10 Hz each): each event-loop pass stays short.
        self._frame = (self._frame + 1) % 3
        if self._frame == 0 and self._executing:
            self.measured.redraw()
            self.commanded.redraw()
            if status.contact is not None:
                self.force_live.redraw()
        elif self._frame == 1 and status.q is not None and (self._executing or self.checked is None):
            self.view.set_configuration(status.q)
        elif self._frame == 2 and self._executing:
            self.progress.setValue(int(1000 * status.progress))
            # The bar shows the running part: the approach to the start, then the motion itself.
            what = "Moving to the start" if status.run_kind is RunKind.APPROACH else "Executing"
            if status.contact is not None:  # a compliant motion's error is the TCP's, in mm
                self.run_label.setText(f"{what} {self._pressing_how}: {100 * status.progress:.0f} %, "
                                       f"{CONTACT_WORDS[status.contact.mode]} "
                                       f"(wanted {status.contact.wanted:.1f} N, measured {status.contact.measured:.1f} N), "
                                       f"TCP {status.tracking_error * 1000:.1f} mm off the path")
            else:
                self.run_label.setText(f"{what}: {100 * status.progress:.0f} %, tracking error "
                                       f"{status.tracking_error * 1000:.1f} mrad")

    @Slot(object)
    def _on_status(self, status) -> None:
        if status.state is EngineState.FAULT and self._executing:
            self._executing = False
            self.run_label.setText(f"Stopped by a fault: {status.message}")
            self.run_label.setStyleSheet(ERROR_STYLE)
        if status.state is EngineState.FAULT:
            self.invalidate("the robot reported a fault")
        elif status.state is EngineState.STOPPING:
            self.invalidate("STOP was pressed")
        self._update_buttons()

    @Slot(object)
    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is not EventKind.RUN_ENDED or event.run_id not in self._runs_in_flight:
            return
        self._runs_in_flight.discard(event.run_id)
        result = event.result
        if result.kind is RunKind.APPROACH and result.completed:
            self.run_label.setText("At the start; executing…")
            return
        self._runs_in_flight.clear()
        self._finished(result)

    def _finished(self, result: RunResult) -> None:
        self._executing = False
        completed = result.completed
        self._stopped_at = None
        if (result.kind is RunKind.PLAN and not completed and self._running is not None and not self._running[1]
                and result.samples_total > 1):
            # samples_executed counts the samples passed: the last one passed is one before.
            share = min(1.0, max(0, result.samples_executed - 1) / (result.samples_total - 1))
            self._stopped_at = (self._running[0], share, np.asarray(result.final_q, dtype=float).copy())
        self.progress.setValue(1000 if completed else self.progress.value())
        figures = f" Tracking error {result.describe_tracking()}." if result.cycles else ""
        what = "the approach to the start" if result.kind is RunKind.APPROACH else "the motion"
        self.run_label.setText(("Last run completed." if completed else f"Last run stopped ({what}): {result.reason}.")
                               + figures)
        self.run_label.setStyleSheet("" if completed else ERROR_STYLE)
        self.invalidate("the motion ran" if completed else "the motion was stopped")

