"""Learn tab (docs/screens.md): a recording (or several) and a formulation in, a previewed and saved motion out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal, Slot
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFormLayout,
    QGroupBox,
    QLineEdit,
    QListWidget,
    QListWidgetItem,
    QProgressBar,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.core.errors import InputError
from kinteach_gui.engine.states import EngineState
from kinteach_gui.core.roles import Permission
from kinteach_gui.motion.joint_dmp import ALPHA_X
from kinteach_gui.motion.several_demonstrations import SPREAD_LIMIT_M, UncertainPart
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.storage.workspace import EntryKind, validate_name
from kinteach_gui.teaching.learning import FORMULATION_LABELS, PARAMETERS_BY_FORMULATION, LearnParameters, LearnResult, learn
from kinteach_gui.ui.access import denied
from kinteach_gui.ui.fields import ERROR_STYLE, CheckedField, number_parser
from kinteach_gui.teaching.learning_several import SeveralResult, learn_several
from kinteach_gui.ui.plots import AXIS_NAMES, SERIES_COLORS, make_plot, pen
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label, refill_combo, select_data
from kinteach_gui.ui.worker import Job

OK_STYLE = "color: #1b5e20;"
STALE_STYLE = "color: #8a5a00;"


#: What each parameter is, its unit and its range (the fields refuse values outside it).
END_AT_REST_TIP = ("Fit the motion to arrive at its goal at rest at τ where the demonstration ends at rest. "
                   "Unchecked: the plain least-squares fit, which keeps the recording's end noise and is still "
                   "moving at τ, so a plan's arrival can jump with the goal")
PARAMETER_TIPS = {
    "k": "Stiffness of the DMP's spring toward the goal [1/s²], 0.01 to 100000: higher pulls harder",
    "d": "Damping of the DMP [1/s], 0.01 to 10000; critically damped at D = 2√K (linked by default)",
    "n_bases": "Gaussian basis functions of the forcing term, 1 to 1000: more follow finer detail "
               "(and more of the demonstration's noise)",
    "width": "Width of each basis function relative to their spacing, 0.01 to 100",
    "alpha_x": "Decay rate of the phase [per τ], 0.01 to 100; ln 100 = 4.605: the phase is 1 % at τ",
    "dt": "Resampling period of the demonstration [s], 0.0001 to 0.1; blank: the recording's own period",
    "regularization": "Ridge regularisation of the weights' fit (no unit), 0 to 1000; raise it when the fit "
                      "is ill-conditioned (many bases, a short demonstration)",
}


MODEL_LABELS = {"gmr": "GMR: a Gaussian mixture (K by BIC)",
                "bgmm": "Bayesian GMM: uncertain where demonstrations are missing"}
EXTRA_TIP = ("Tick other demonstrations of the same motion to learn their aligned mean. Click again for a partial "
             "demonstration (▣): one of a part only, aligned to where it matches the motion; a third click unticks it.")
#: A click moves a recording on: not used → a whole demonstration → a partial one → not used.
NEXT_STATE = {Qt.CheckState.Unchecked: Qt.CheckState.Checked, Qt.CheckState.Checked: Qt.CheckState.PartiallyChecked,
              Qt.CheckState.PartiallyChecked: Qt.CheckState.Unchecked}


FORCE_TIP = ("Learn the force the tool pressed with along its own axis (force_z [N]) as one more dimension, on the "
             "joints' phase; it keeps its own start and goal (0 in the air) whatever start and goal the motion is given. "
             "The recording needs a force/torque sensor between flange and tool; the joint formulation only")


class LearnTab(QWidget):
    """Choose a recording (or several) and a formulation, set the parameters, learn in the background, preview, save.

    Signals
    -------
    redemonstrateRequested(object)
        The `UncertainPart` the person is asked to demonstrate again (the robot is on its way to its start;
        the app shows the Record tab).
    """

    redemonstrateRequested = Signal(object)

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.result: LearnResult | None = None
        self.several: SeveralResult | None = None
        self._known_recordings: set[str] | None = None  # while a part is demonstrated again: the ones before
        self._extra_states: dict[str, Qt.CheckState] = {}  # as last shown: a click's new state follows from it
        self._chosen: tuple[object, tuple, tuple] | None = None  # (main, whole, partial) the preview was learned from
        self._setting = False  # set_extra is setting a state (not a click)
        self._move_job: Job | None = None
        self.saved_path: Path | None = None
        self._job: Job | None = None
        self._build()
        session.libraryChanged.connect(self.refresh_recordings)
        session.trimChanged.connect(lambda _: self._invalidate("the trim threshold changed"))
        self.refresh_recordings()
        self._formulation_changed()

    def _build(self) -> None:
        controls = QVBoxLayout()
        source = QGroupBox("1 · Demonstration and formulation")
        f = QFormLayout(source)
        self.recording_combo = QComboBox()
        self.recording_combo.setObjectName("learnRecording")
        self.recording_combo.currentIndexChanged.connect(lambda _: self._main_changed())
        # (the other recordings' list is built below; the combo is filled once it exists)
        self.recording_combo.setToolTip("The demonstration to learn from (recorded in the Record tab, or imported)")
        f.addRow("Recording", self.recording_combo)
        self.formulation_combo = QComboBox()
        for key, label in FORMULATION_LABELS.items():
            self.formulation_combo.addItem(label, key)
        self.formulation_combo.currentIndexChanged.connect(self._formulation_changed)
        self.formulation_combo.setToolTip("How the motion is represented: in joint space, as a tool path (Cartesian), "
                                          "ROS-DMP compatible, or reversible (it can run backwards along its path)")
        f.addRow("Formulation", self.formulation_combo)
        self.extra_list = QListWidget()
        self.extra_list.setObjectName("learnExtraRecordings")
        self.extra_list.setMaximumHeight(96)
        self.extra_list.setToolTip(EXTRA_TIP)
        self.extra_list.itemChanged.connect(self._item_clicked)
        f.addRow("Also from", self.extra_list)
        self.model_combo = QComboBox()
        self.model_combo.setObjectName("learnModel")
        for key, label in MODEL_LABELS.items():
            self.model_combo.addItem(label, key)
        self.model_combo.currentIndexChanged.connect(lambda _: self._invalidate("the model changed"))
        self.model_combo.setToolTip("How several demonstrations are combined into one mean path with its spread")
        f.addRow("Model", self.model_combo)
        controls.addWidget(source)

        params = QGroupBox("2 · Parameters")
        p = QFormLayout(params)
        self.fields: dict[str, CheckedField] = {
            "k": CheckedField(number_parser("K", 0.01, 1e5), "100"),
            "d": CheckedField(number_parser("D", 0.01, 1e4), "20"),
            "n_bases": CheckedField(number_parser("basis functions", 1, 1000, whole=True), "50"),
            "width": CheckedField(number_parser("basis width", 0.01, 100), "1"),
            "alpha_x": CheckedField(number_parser("α_x", 0.01, 100), f"{ALPHA_X:.6f}"),  # ln 100
            "dt": CheckedField(number_parser("dt", 0.0001, 0.1, blank=None), "", "the recording's period"),
            "regularization": CheckedField(number_parser("regularisation", 0.0, 1e3), "1e-8"),
        }
        labels = {"k": "K (stiffness) [1/s²]", "d": "D (damping) [1/s]", "n_bases": "Basis functions",
                  "width": "Basis width", "alpha_x": "α_x (phase decay)", "dt": "dt [s]", "regularization": "Regularisation"}
        self._defaults = {key: field.text() for key, field in self.fields.items()}
        for key, field in self.fields.items():
            field.setObjectName(f"param_{key}")
            field.changed.connect(self._parameters_edited)
            field.edit.setToolTip(PARAMETER_TIPS[key])
            p.addRow(labels[key], field)
            if key == "d":
                self.link_d = QCheckBox("linked to K: D = 2√K")
                self.link_d.setChecked(True)
                self.link_d.toggled.connect(self._link_toggled)
                p.addRow("", self.link_d)
        self.fields["k"].changed.connect(self._sync_d)
        self.stamps_combo = QComboBox()
        self.stamps_combo.setObjectName("param_stamps")
        self.stamps_combo.addItem("as recorded", "recorded")
        self.stamps_combo.addItem("period × sample index (ROS DMP tutorial, thesis)", "index")
        self.stamps_combo.currentIndexChanged.connect(lambda _: self._parameters_edited())
        self.stamps_combo.setToolTip("The time of each sample: as the recorder stamped it, or the period times the "
                                     "sample index (how the ROS DMP tutorial and the thesis learned)")
        p.addRow("Time stamps", self.stamps_combo)
        self.end_at_rest_check = QCheckBox("at its goal and at rest at τ")
        self.end_at_rest_check.setObjectName("param_end_at_rest")
        self.end_at_rest_check.setChecked(True)
        self.end_at_rest_check.toggled.connect(lambda _: self._parameters_edited())
        self.end_at_rest_check.setToolTip(END_AT_REST_TIP)
        p.addRow("End", self.end_at_rest_check)
        self.force_check = QCheckBox("learn the contact force too")
        self.force_check.setObjectName("param_force")
        self.force_check.toggled.connect(lambda _: self._parameters_edited())
        self.force_check.setToolTip(FORCE_TIP)
        p.addRow("Force", self.force_check)
        self.defaults_button = QPushButton("Reset to defaults")
        self.defaults_button.setObjectName("learnDefaults")
        self.defaults_button.setToolTip("K 100, D 20 (linked: 2√K), 50 basis functions of width 1, α_x = ln 100, "
                                        "the recording's period, regularisation 1e-8, time stamps as recorded, "
                                        "at rest at τ")
        self.defaults_button.clicked.connect(self.reset_parameters)
        p.addRow("", self.defaults_button)
        controls.addWidget(params)

        self.learn_box = run = QGroupBox("3 · Learn and preview")
        r = QVBoxLayout(run)
        self.learn_button = QPushButton("Learn")
        self.learn_button.setObjectName("learnButton")
        self.learn_button.clicked.connect(self.start_learning)
        r.addWidget(self.learn_button)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1)
        self.progress.setValue(0)
        self.progress.setTextVisible(False)
        self.progress.setMaximumHeight(8)
        r.addWidget(self.progress)
        self.result_label = note_label("Choose a recording and press Learn.", "")
        self.result_label.setObjectName("learnResult")
        r.addWidget(self.result_label)
        self.parts_list = QListWidget()
        self.parts_list.setObjectName("learnUncertainParts")
        self.parts_list.setMaximumHeight(90)
        self.parts_list.setWordWrap(True)
        self.parts_list.setToolTip("Where the demonstrations disagree, or too few cover the motion: "
                                   "demonstrate that part again")
        self.parts_list.currentRowChanged.connect(lambda _: self._update_redemonstrate())
        self.parts_list.setVisible(False)
        r.addWidget(self.parts_list)
        self.redemonstrate_button = QPushButton("Demonstrate this part again")
        self.redemonstrate_button.setObjectName("redemonstrateButton")
        self.redemonstrate_button.setToolTip("Moves the robot (slowly, checked) to the part's start; then record the "
                                             "part in the Record tab. The recording is added here as a partial "
                                             "demonstration: press Learn to update the motion with it")
        self.redemonstrate_button.clicked.connect(self.redemonstrate)
        self.redemonstrate_button.setVisible(False)
        r.addWidget(self.redemonstrate_button)
        controls.addWidget(run)

        self.save_box = save = QGroupBox("4 · Save to the motion library")
        s = QFormLayout(save)
        self.name_edit = QLineEdit()
        self.name_edit.textChanged.connect(self._check_save)
        self.name_edit.setToolTip("The motion's name in the library; saving again adds a version under it")
        s.addRow("Motion name", self.name_edit)
        self.save_button = QPushButton("Save motion")
        self.save_button.setObjectName("saveMotionButton")
        self.save_button.clicked.connect(self.save_motion)
        s.addRow(self.save_button)
        self.save_label = note_label(style="")
        s.addRow(self.save_label)
        controls.addWidget(save)
        controls.addStretch(1)

        self.joint_plot = make_plot("Demonstration (solid) vs reproduction (dashed)", "q", "rad")
        # Where the two curves lie on each other (they do, within a few mrad) the error shows what the eye cannot.
        self.error_plot = make_plot("Reproduction − demonstration", "error", "mrad")
        self.view = SceneView(self.session.model, self.session.scene)
        self.session.sceneChanged.connect(lambda: self.view.set_scene(self.session.scene))
        self.force_plot = make_plot("Contact force along the tool axis: demonstration (solid), reproduction (dashed)",
                                    "force", "N")
        self.force_plot.hide()  # for a motion learned with its force
        lay_out_tab(self, controls, [self.joint_plot, self.error_plot, self.force_plot, self.view], [300, 190, 160, 330],
                    (340, 440))
        self._check_save()

    # ------------------------------------------------------------ inputs
    @Slot()
    def reset_parameters(self) -> None:
        """Every parameter back to its default (the preview is then out of date)."""
        self.link_d.setChecked(True)
        for key, field in self.fields.items():
            field.setText(self._defaults[key])
        self.stamps_combo.setCurrentIndex(0)
        self.end_at_rest_check.setChecked(True)
        self.force_check.setChecked(False)

    @Slot()
    def refresh_recordings(self) -> None:
        recordings = [(e.name, str(e.path)) for e in self.session.entries
                      if e.kind is EntryKind.RECORDING and e.damaged is None]
        if refill_combo(self.recording_combo, recordings):
            self._invalidate("another recording is selected")
        self._refill_extras(recordings)
        self._update_learn_button()

    def _refill_extras(self, recordings: list[tuple[str, str]]) -> None:
        """The other recordings, ticked as they were; a recording made to demonstrate a part again comes ticked partial."""
        states = dict(self._extra_states)
        new = [] if self._known_recordings is None else [p for _, p in recordings if p not in self._known_recordings]
        for path in new:
            states[path] = Qt.CheckState.PartiallyChecked
        if new:
            self._known_recordings = None
        self.extra_list.blockSignals(True)
        self.extra_list.clear()
        self._extra_states = {}
        for name, path in recordings:
            item = QListWidgetItem(name)
            item.setData(Qt.ItemDataRole.UserRole, path)
            item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
            item.setCheckState(states.get(path, Qt.CheckState.Unchecked))
            self._extra_states[path] = item.checkState()
            self.extra_list.addItem(item)
        self.extra_list.blockSignals(False)
        self._main_changed()
        if new:
            self.result_label.setText(f"{Path(new[0]).name} is added as a partial demonstration (▣); press Learn to "
                                      "update the motion with it.")
            self.result_label.setStyleSheet(STALE_STYLE)

    def _main_changed(self) -> None:
        """The main recording is not offered among the others (greyed)."""
        main = self.recording_combo.currentData()
        self.extra_list.blockSignals(True)
        for i in range(self.extra_list.count()):
            item = self.extra_list.item(i)
            enabled = item.data(Qt.ItemDataRole.UserRole) != main
            flags = item.flags()
            item.setFlags(flags | Qt.ItemFlag.ItemIsEnabled if enabled else flags & ~Qt.ItemFlag.ItemIsEnabled)
            item.setToolTip("" if enabled else "the recording chosen above")
        self.extra_list.blockSignals(False)
        self._extras_changed()

    @Slot(QListWidgetItem)
    def _item_clicked(self, item: QListWidgetItem) -> None:
        """A click: the recording moves on from its last state (Qt's own cycle puts "partial" first)."""
        path = item.data(Qt.ItemDataRole.UserRole)
        before = self._extra_states.get(path, Qt.CheckState.Unchecked)
        wanted = item.checkState() if self._setting else NEXT_STATE[before]
        self.extra_list.blockSignals(True)
        item.setCheckState(wanted)
        self.extra_list.blockSignals(False)
        self._extra_states[path] = wanted
        self._extras_changed()

    def set_extra(self, path: Path, state: Qt.CheckState = Qt.CheckState.Checked) -> None:
        """Tick ``path`` among the other demonstrations (``PartiallyChecked``: as a partial one)."""
        if str(path) == self.recording_combo.currentData():
            raise InputError(f"{Path(path).name} is the recording chosen above; tick other demonstrations of the motion")
        for i in range(self.extra_list.count()):
            item = self.extra_list.item(i)
            if item.data(Qt.ItemDataRole.UserRole) == str(path):
                self._setting = True
                try:
                    item.setCheckState(state)
                finally:
                    self._setting = False
                return
        raise InputError(f"the recording {path} is not in the library; choose one of those listed")

    def extras(self) -> tuple[list[Path], list[Path]]:
        """The ticked other recordings: (whole, partial), without the main one."""
        main = self.recording_combo.currentData()
        whole, partial = [], []
        for i in range(self.extra_list.count()):
            item = self.extra_list.item(i)
            path = item.data(Qt.ItemDataRole.UserRole)
            if path == main:
                continue
            if item.checkState() is Qt.CheckState.Checked:
                whole.append(Path(path))
            elif item.checkState() is Qt.CheckState.PartiallyChecked:
                partial.append(Path(path))
        return whole, partial

    def _extras_changed(self) -> None:
        whole, partial = self.extras()
        self.model_combo.setEnabled(bool(whole or partial))
        chosen = (self.recording_combo.currentData(), tuple(whole), tuple(partial))
        if chosen != self._chosen:  # a library refresh that changes nothing keeps the preview
            self._chosen = chosen
            self._invalidate("the demonstrations changed")

    def select_recording(self, path: Path) -> None:
        select_data(self.recording_combo, str(path), f"the recording {path.name}")

    @Slot()
    def _formulation_changed(self) -> None:
        used = PARAMETERS_BY_FORMULATION[self.formulation_combo.currentData()]
        for key, field in self.fields.items():
            field.setEnabled(key in used and not (key == "d" and self.link_d.isChecked()))
            field.setToolTip("" if key in used else "not used by this formulation")
        self.stamps_combo.setEnabled("stamps" in used)
        if "stamps" not in used:
            self.stamps_combo.setCurrentIndex(0)
        self.stamps_combo.setToolTip("" if "stamps" in used else "the other formulations learn on the recorded stamps")
        self.end_at_rest_check.setEnabled("end_at_rest" in used)
        self.end_at_rest_check.setToolTip(END_AT_REST_TIP if "end_at_rest" in used
                                          else "the ROS-DMP formulation keeps the original's fit")
        self.force_check.setEnabled("force" in used)
        if "force" not in used:
            self.force_check.setChecked(False)
        self.force_check.setToolTip(FORCE_TIP if "force" in used else "the contact force is learned with the joint formulation")
        self._invalidate("the formulation changed")

    @Slot(bool)
    def _link_toggled(self, linked: bool) -> None:
        self.fields["d"].setEnabled(not linked)
        self._sync_d()

    @Slot()
    def _sync_d(self) -> None:
        if self.link_d.isChecked() and self.fields["k"].valid:
            self.fields["d"].setText(f"{2 * math.sqrt(self.fields['k'].value()):.4g}")

    @Slot()
    def _parameters_edited(self) -> None:
        self._invalidate("the parameters changed")

    def parameters(self) -> LearnParameters:
        """The parameters as typed; raises `InputError` naming the first invalid field."""
        used = PARAMETERS_BY_FORMULATION[self.formulation_combo.currentData()]
        values = {}
        for key in used:
            if key == "d" and self.link_d.isChecked():
                values["d"] = None
                continue
            if key == "stamps":
                values["stamps"] = self.stamps_combo.currentData()
                continue
            if key == "end_at_rest":
                values["end_at_rest"] = self.end_at_rest_check.isChecked()
                continue
            if key == "force":
                values["force"] = self.force_check.isChecked()
                continue
            values[key] = self.fields[key].value()
        if "n_bases" in values:
            values["n_bases"] = int(values["n_bases"])
        return LearnParameters(self.formulation_combo.currentData(), **values).check()

    def _update_learn_button(self) -> None:
        problems = [f.problem() for k, f in self.fields.items() if f.isEnabled() and f.problem()]
        has_recording = self.recording_combo.count() > 0
        self.learn_button.setEnabled(has_recording and not problems and not (self._job and self._job.running))
        if not has_recording:
            self.learn_button.setToolTip("Record or import a demonstration first (Record tab)")
        else:
            self.learn_button.setToolTip(problems[0] if problems else "")

    def _invalidate(self, why: str) -> None:
        """An input changed: the preview no longer matches it and must not be saved."""
        if self.result is not None:
            self.result = None
            self.several = None
            self._known_recordings = None  # a recording made later is not the part asked for
            self._show_parts(())
            self.result_label.setText(f"The preview is out of date ({why}); press Learn again.")
            self.result_label.setStyleSheet(STALE_STYLE)
        # "Saved … v001" was said of the last preview; under another it reads as this one's.
        self.save_label.setText("")
        self.save_label.setStyleSheet("")
        self._update_learn_button()
        self._check_save()

    # ------------------------------------------------------------ learning
    @Slot()
    def start_learning(self) -> None:
        try:
            parameters = self.parameters()
        except InputError as exc:
            self.result_label.setText(str(exc))
            self.result_label.setStyleSheet(ERROR_STYLE)
            return
        path = Path(self.recording_combo.currentData())
        model, scene, trim = self.session.model, self.session.scene, self.session.trim_threshold
        whole, partial = self.extras()
        method = self.model_combo.currentData()

        def work() -> LearnResult | SeveralResult:
            demo = load_demonstration(path, model.joint_names, trim_threshold=trim)
            if not (whole or partial):
                return learn(demo, parameters, model, scene, name=path.name)
            others = [load_demonstration(p, model.joint_names, trim_threshold=trim) for p in whole]
            parts = [load_demonstration(p, model.joint_names, trim_threshold=trim) for p in partial]
            return learn_several([demo, *others], parameters, model, scene, name=path.name, method=method, partial=parts)

        self.result = None
        self.several = None
        self._show_parts(())
        self._job = Job(work, self)
        self._job.finished.connect(self._learned)
        self._job.failed.connect(self._learn_failed)
        self.progress.setRange(0, 0)  # busy
        self.result_label.setText(f"Learning from {path.name}" + (f" and {len(whole) + len(partial)} more…" if whole or partial
                                                                 else "…"))
        self.result_label.setStyleSheet("")
        self._job.start()
        self._update_learn_button()
        self._check_save()

    @property
    def busy(self) -> bool:
        return self._job is not None and self._job.running

    @Slot(object)
    def _learned(self, outcome: LearnResult | SeveralResult) -> None:
        self.progress.setRange(0, 1)
        self.progress.setValue(1)
        several = outcome if isinstance(outcome, SeveralResult) else None
        result = several.learned if several else outcome
        self.result, self.several = result, several
        notes = "".join(f"\nNote: {note[0].upper()}{note[1:]}." for note in result.notes)
        combined = (f"Combined: {several.summary()} (aligned in {several.alignment_ms:.0f} ms, modelled in "
                    f"{several.model_ms:.0f} ms).\n" if several else "")
        self.result_label.setText(
            f"{combined}Learned: {FORMULATION_LABELS[result.motion.formulation]}, from {len(result.times)} samples "
            f"({result.times[-1]:.2f} s) in {result.learn_ms:.1f} ms.\n"
            f"Reproduction error: {result.summary()}.{notes}")
        self.result_label.setStyleSheet(OK_STYLE)
        if not self.name_edit.text().strip():
            self.name_edit.setText(result.demonstration.source.name)
        self._show_parts(several.parts if several else ())
        if several:
            self._plot_several(several)
            self._plot_force(None)
        else:
            self._plot(result)
        self._update_learn_button()
        self._check_save()

    @Slot(str)
    def _learn_failed(self, message: str) -> None:
        self.several = None
        self._show_parts(())
        self.progress.setRange(0, 1)
        self.progress.setValue(0)
        self.result_label.setText(f"Not learned: {message}")
        self.result_label.setStyleSheet(ERROR_STYLE)
        self._update_learn_button()

    def _plot(self, result: LearnResult) -> None:
        plot = self.joint_plot
        plot.clear()
        plot.setTitle("Demonstration (solid) vs reproduction (dashed)")
        self.error_plot.setTitle("Reproduction − demonstration")
        self.view.set_path("mean", None)
        self.view.set_tube(None, None)
        plot.setLabel("left", "TCP position" if result.unit == "m" else "q", units=result.unit)
        errors = self.error_plot
        errors.clear()
        errors.setLabel("left", "error", units="mm" if result.unit == "m" else "mrad")
        for i, name in enumerate(result.value_names[: result.demonstrated.shape[1]]):
            plot.plot(result.times, result.demonstrated[:, i], pen=pen(i), name=name)
            plot.plot(result.times, result.reproduced[:, i], pen=pen(i, dashed=True, width=2.2))
            errors.plot(result.times, 1000.0 * (result.reproduced[:, i] - result.demonstrated[:, i]), pen=pen(i), name=name)
        self.view.set_path("demo", result.demonstrated_tcp)
        self.view.set_path("reproduction", result.reproduced_tcp)
        self.view.set_configuration(result.demonstrated[0] if result.unit == "rad" else self.session.model.home)
        self._plot_force(result)

    def _plot_force(self, result: LearnResult | None) -> None:
        """The learned contact force against the demonstration's, or nothing for a motion without one."""
        force = self.force_plot
        force.clear()
        if result is None or result.demonstrated_force is None:
            force.hide()
            return
        force.plot(result.times, result.demonstrated_force, pen=pen(2), name="demonstrated")
        force.plot(result.times, result.reproduced_force, pen=pen(2, dashed=True, width=2.2), name="reproduced")
        force.show()

    def _plot_several(self, several: SeveralResult) -> None:
        """Aligned demonstrations (thin), the mean with its ±2σ band per axis; the spread with the parts to redo."""
        path = several.mean_path
        t = path.times
        plot = self.joint_plot
        plot.clear()
        plot.setTitle("Aligned demonstrations (thin), mean ± 2σ (band)")
        plot.setLabel("left", "TCP position", units="m")
        band = path.position_band()
        for axis in range(3):
            color = SERIES_COLORS[axis]
            for aligned, role in zip(several.aligned_tcp, several.roles, strict=True):
                style = Qt.PenStyle.DotLine if role == "outlier" else Qt.PenStyle.SolidLine
                plot.plot(t, aligned[:, axis], pen=pg.mkPen((*color, 110), width=1, style=style), connect="finite")
            low = plot.plot(t, path.position[:, axis] - band[:, axis], pen=pg.mkPen((*color, 60)))
            high = plot.plot(t, path.position[:, axis] + band[:, axis], pen=pg.mkPen((*color, 60)))
            plot.addItem(pg.FillBetweenItem(low, high, brush=pg.mkBrush(*color, 50)))
            plot.plot(t, path.position[:, axis], pen=pen(axis, width=2.4), name=f"{AXIS_NAMES[axis]} mean")
        spread = self.error_plot
        spread.clear()
        spread.setTitle("Spread of the demonstrations: 2σ of the TCP position (shaded: demonstrate again)")
        spread.setLabel("left", "2σ", units="mm")
        spread.plot(t, path.position_spread * 1000, pen=pen(0, width=2), name="2σ")
        spread.addItem(pg.InfiniteLine(SPREAD_LIMIT_M * 1000, angle=0, pen=pg.mkPen((200, 60, 40), style=Qt.PenStyle.DashLine),
                                       label="limit", labelOpts={"position": 0.95, "color": (200, 60, 40)}))
        for part in several.parts:
            spread.addItem(pg.LinearRegionItem((part.start_s, part.end_s), movable=False, brush=pg.mkBrush(230, 120, 40, 60)))
        self.view.set_path("demo", None)
        self.view.set_path("reproduction", several.learned.reproduced_tcp)
        self.view.set_path("mean", path.position)
        self.view.set_tube(path.position, path.position_spread)
        self.view.set_configuration(several.learned.demonstration.positions[0])

    def _show_parts(self, parts: tuple[UncertainPart, ...]) -> None:
        self.parts_list.clear()
        for part in parts:
            text = f"{part.start_s:.2f}–{part.end_s:.2f} s: {part.reason}"
            item = QListWidgetItem(text)
            item.setToolTip(f"{text} (phase {part.start_phase:.2f}–{part.end_phase:.2f}; 2σ up to "
                            f"{part.spread_m * 1000:.1f} mm; covered by {part.coverage})")
            self.parts_list.addItem(item)
        self.parts_list.setVisible(bool(parts))
        self.redemonstrate_button.setVisible(bool(parts))
        if parts:
            self.parts_list.setCurrentRow(0)
        self._update_redemonstrate()

    def _update_redemonstrate(self) -> None:
        ok = self.several is not None and 0 <= self.parts_list.currentRow() < len(self.several.parts)
        self.redemonstrate_button.setEnabled(ok)

    @Slot()
    def redemonstrate(self) -> None:
        """Move (checked, slowly) to the chosen part's start and ask for a partial demonstration of it."""
        if self.several is None or not 0 <= self.parts_list.currentRow() < len(self.several.parts):
            return
        if (why := denied(self.session.engine.identity, Permission.RECORD)) is not None:
            self.result_label.setText(f"Not moved: {why}.")
            self.result_label.setStyleSheet(ERROR_STYLE)
            return
        part = self.several.parts[self.parts_list.currentRow()]
        demo = self.several.learned.demonstration
        q = demo.positions[int(np.searchsorted(demo.times, part.start_s))]  # the joints there (Cartesian: the reference's)
        engine = self.session.engine
        if engine.status.state is EngineState.FREEDRIVE:
            engine.set_freedrive(False)  # the arm holds for the move, as the Move tab's moves do
        self._move_job = Job(lambda: engine.move_to(q), self)  # the gate's check off the GUI thread
        self._move_job.failed.connect(self._move_failed)
        self._move_job.start()
        self._known_recordings = {self.extra_list.item(i).data(Qt.ItemDataRole.UserRole)
                                  for i in range(self.extra_list.count())}
        self.result_label.setText(f"Moving to the start of {part.start_s:.2f}–{part.end_s:.2f} s. Record that part in the "
                                  "Record tab; the recording is added here as a partial demonstration.")
        self.result_label.setStyleSheet(STALE_STYLE)
        self.redemonstrateRequested.emit(part)

    @Slot(str)
    def _move_failed(self, message: str) -> None:
        self._known_recordings = None
        self.result_label.setText(f"Not moved to the part's start: {message}")
        self.result_label.setStyleSheet(ERROR_STYLE)

    # -------------------------------------------------------------- saving
    @Slot()
    def _check_save(self) -> None:
        ok = self.result is not None
        problem = None
        if ok:
            try:
                validate_name(self.name_edit.text())
            except InputError as exc:
                problem, ok = str(exc), False
        self.save_button.setEnabled(ok)
        self.save_button.setToolTip(problem or ("" if self.result else "Learn a motion first"))

    @Slot()
    def save_motion(self) -> Path | None:
        if (why := denied(self.session.engine.identity, Permission.LEARN)) is not None:
            self.save_label.setText(f"Not saved: {why}.")
            return None
        if self.result is None:
            return None
        motion = self.result.motion
        named = MotionFile(**{**motion.__dict__, "name": self.name_edit.text().strip()})
        try:
            path = self.session.workspace.save_motion_version(named)
        except (InputError, OSError) as exc:
            self.save_label.setText(f"Not saved: {exc}")
            self.save_label.setStyleSheet(ERROR_STYLE)
            return None
        self.saved_path = path
        self.save_label.setText(f"Saved {path.parent.name} {path.stem} to the library.")
        self.save_label.setStyleSheet(OK_STYLE)
        self.session.refresh_library()
        return path

