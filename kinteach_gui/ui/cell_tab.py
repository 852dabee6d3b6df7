"""The Settings tab: the cell's safety settings — its scene (table, obstacles) with a 3D preview, the
clearance, the joint margin and the speed limit — stored in the workspace (``safety.yaml`` and a
file in ``scenes/``) and applied to the engine's gate.

Applying writes both files first (atomically), then hands the scene read back from its file to the
engine, so what the gate checks under is exactly what is stored. The engine applies it only while
the robot is idle; every check made before is void from then on (a new gate), and the status bar
shows the new checksum. Before anything is applied, the edited settings are tried at the arm's
present pose and at home, off the GUI thread: a clearance the robot's own links do not keep
there, or an obstacle that the arm stands in, is said plainly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from PySide6.QtCore import QTimer, Slot
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLineEdit,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.core.errors import KinTeachError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.engine.cell import cell_options
from kinteach_gui.engine.events import EngineEvent, EventKind
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.scene import Scene, default_scene, load_scene
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions, safety_digest
from kinteach_gui.storage.atomic import atomic_write_text
from kinteach_gui.storage.cell_settings import (
    RANGES,
    CellSettings,
    check_scene_name,
    read_cell_settings,
    write_cell_settings,
)
from kinteach_gui.ui.scene_editor import SceneEditor
from kinteach_gui.ui.scene_view import SceneView
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label
from kinteach_gui.ui.worker import Job

ERROR_STYLE = "color: #b3261e;"
OK_STYLE = "color: #1b5e20;"
WARN_STYLE = "color: #8a5300;"
DEFAULT_SCENE = ""  # the combo's data for the built-in default cell
NEW_SCENE_FILE = "cell scene.yaml"
#: Edits are tried this long after the last one [ms] (a spin box held down changes many times a second).
PREVIEW_DELAY_MS = 300


def _spin(low: float, high: float, decimals: int, suffix: str, tip: str) -> QDoubleSpinBox:
    spin = QDoubleSpinBox()
    spin.setRange(low, high)
    spin.setDecimals(decimals)
    spin.setSuffix(suffix)
    spin.setKeyboardTracking(False)
    spin.setToolTip(tip)
    return spin


class CellTab(QWidget):
    """Edit, try and apply the cell's safety settings."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.engine = session.engine
        self.root = session.workspace.root
        self._preview_job: Job | None = None
        self._preview_again = False
        self._edited_scene: Scene | None = None
        self._unchanged = True  # the edited settings are those in force
        self._in_force: dict[QDoubleSpinBox, tuple[float, float]] = {}  # spin → (its value shown, the exact one)
        self._applying = False
        self._build()
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(PREVIEW_DELAY_MS)
        self._timer.timeout.connect(self._try_edit)
        session.events.event.connect(self._on_event)
        session.events.status.connect(lambda _: self._update_buttons())
        session.feed.updated.connect(self._on_feed)
        self.revert()

    # -------------------------------------------------------------- layout
    def _build(self) -> None:
        controls = QVBoxLayout()
        self.limits_box = limits = QGroupBox("1 · Safety limits")
        f = QFormLayout(limits)
        low, high = RANGES["clearance_m"]
        self.clearance = _spin(low * 1000, high * 1000, 1, " mm",
                               "Gap every pair that must not touch keeps: robot links, tool, table and obstacles [mm] "
                               "(covers model and tracking error)")
        low, high = RANGES["joint_margin_rad"]
        self.joint_margin = _spin(np.degrees(low), np.degrees(high), 2, " °",
                                  "Distance every motion keeps inside each joint's position limits [°]")
        low, high = RANGES["speed_limit"]
        self.speed_limit = _spin(low * 100, high * 100, 0, " %",
                                 "Share of each joint's rated velocity and acceleration limits any motion may use [%]; "
                                 "plans faster than this fail their check with a slower timing offered")
        f.addRow("Clearance", self.clearance)
        f.addRow("Joint margin", self.joint_margin)
        f.addRow("Speed limit", self.speed_limit)
        controls.addWidget(limits)

        self.scene_box = scene_box = QGroupBox("2 · Scene")
        s = QVBoxLayout(scene_box)
        pick = QFormLayout()
        self.scene_combo = QComboBox()
        self.scene_combo.setToolTip("Start from the built-in cell or a scene of this workspace's scenes/ folder")
        pick.addRow("Start from", self.scene_combo)
        self.file_edit = QLineEdit()
        self.file_edit.setToolTip("The file in the workspace's scenes/ folder the edited scene is saved as (.yaml)")
        pick.addRow("Save as", self.file_edit)
        s.addLayout(pick)
        self.editor = SceneEditor()
        s.addWidget(self.editor)
        controls.addWidget(scene_box)

        # Beside the preview, not at the foot of the column: always in sight, whatever the window's height.
        apply_box = QGroupBox("3 · Apply")
        a = QVBoxLayout(apply_box)
        self.checksum_label = note_label()
        self.problem_label = note_label()
        self.result_label = note_label()
        a.addWidget(self.checksum_label)
        a.addWidget(self.problem_label)
        row = QHBoxLayout()
        self.apply_button = QPushButton("Save and apply")
        self.apply_button.setToolTip("Store these settings in the workspace and check every motion under them from now on "
                                     "(the robot must be idle; earlier checks become void)")
        self.revert_button = QPushButton("Revert")
        self.revert_button.setToolTip("Back to the settings in force")
        row.addWidget(self.apply_button)
        row.addWidget(self.revert_button)
        a.addLayout(row)
        a.addWidget(self.result_label)
        a.addStretch(1)
        controls.addStretch(1)

        self.view = SceneView(self.session.model, self.session.scene)
        lay_out_tab(self, controls, [self.view, apply_box], [700, 200], (400, 520))

        for spin in (self.clearance, self.joint_margin, self.speed_limit):
            spin.valueChanged.connect(self._edited)
        self.editor.edited.connect(self._edited)
        self.file_edit.textEdited.connect(self._edited)
        self.scene_combo.activated.connect(self._start_from)
        self.apply_button.clicked.connect(self.apply)
        self.revert_button.clicked.connect(self.revert)

    # ----------------------------------------------------------------- API
    def settings(self) -> CellSettings:
        """The edited limits with the scene file they name (`InputError` when a value is out of range)."""
        return CellSettings(scene=check_scene_name(self.file_edit.text()),
                            clearance_m=self._exact(self.clearance, self.clearance.value() / 1000),
                            joint_margin_rad=self._exact(self.joint_margin, float(np.radians(self.joint_margin.value()))),
                            speed_limit=self._exact(self.speed_limit, self.speed_limit.value() / 100))

    def _exact(self, spin: QDoubleSpinBox, typed: float) -> float:
        """The value in force while ``spin`` still shows it (rounded to its decimals: 0.01 rad shows as 0.57°), else
        what was typed."""
        shown, exact = self._in_force.get(spin, (None, None))
        return exact if spin.value() == shown else typed

    @Slot()
    def revert(self) -> None:
        """Show the settings in force: the engine's scene and options."""
        options: ValidationOptions = self.engine.gate_options
        scene = self.engine.scene
        try:
            stored = read_cell_settings(self.root)
        except KinTeachError as exc:  # connecting would have failed; keep the screen usable anyway
            stored = CellSettings()
            self.result_label.setText(str(exc))
            self.result_label.setStyleSheet(ERROR_STYLE)
        self._in_force = {}
        for spin, value, exact in ((self.clearance, options.clearance_m * 1000, options.clearance_m),
                                   (self.joint_margin, float(np.degrees(options.joint_margin_rad)), options.joint_margin_rad),
                                   (self.speed_limit, options.speed_limit * 100, options.speed_limit)):
            spin.blockSignals(True)
            spin.setValue(value)
            spin.blockSignals(False)
            self._in_force[spin] = (spin.value(), exact)
        self._refill_scenes(stored.scene or DEFAULT_SCENE)
        self.file_edit.setText(stored.scene or NEW_SCENE_FILE)
        self.editor.load(scene, self._base_dir(stored.scene))
        self._timer.stop()
        self._try_edit()

    @Slot()
    def apply(self) -> None:
        """Save the edited settings to the workspace and hand them to the engine."""
        try:
            settings = self.settings()
            scene_path = self.root / "scenes" / settings.scene
            self.editor.scene(scene_path.parent)  # every field checked before anything is written
            scene_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(scene_path, "# KinTeach scene (metres, radians), saved on the Settings tab\n"
                              + _yaml(self.editor.source()))
            scene = load_scene(scene_path)  # exactly what is stored is what the gate checks under
            write_cell_settings(self.root, settings)
            self._applying = True
            self.engine.apply_cell(scene, cell_options(settings))
        except (KinTeachError, OSError) as exc:
            self._applying = False
            self._say(f"Not applied: {exc}", ERROR_STYLE)
            return
        self._say(f"Saved to {self.root.name}/safety.yaml and scenes/{settings.scene}; applying…", WARN_STYLE)
        self._update_buttons()

    # ------------------------------------------------------------ internal
    def _base_dir(self, scene_file: str | None) -> Path:
        return self.root / "scenes" if scene_file else resource_path("scenes", "default.yaml").parent

    def _refill_scenes(self, current: str) -> None:
        self.scene_combo.clear()
        self.scene_combo.addItem("Built-in cell (1 × 1 m table, gripper)", DEFAULT_SCENE)
        folder = self.root / "scenes"
        for path in sorted(folder.glob("*.y*ml")) if folder.is_dir() else []:
            self.scene_combo.addItem(path.name, path.name)
        index = self.scene_combo.findData(current)
        self.scene_combo.setCurrentIndex(max(index, 0))

    @Slot(int)
    def _start_from(self, index: int) -> None:
        name = self.scene_combo.itemData(index)
        try:
            scene = default_scene() if name == DEFAULT_SCENE else load_scene(self.root / "scenes" / name)
        except KinTeachError as exc:
            self._say(f"Cannot start from {name}: {exc}", ERROR_STYLE)
            return
        self.editor.load(scene, self._base_dir(name or None))
        self.file_edit.setText(name or NEW_SCENE_FILE)
        self._edited()

    def _edited(self, *_: object) -> None:
        self._timer.start()
        self._update_buttons()

    def _try_edit(self) -> None:
        """The edited settings: checked field by field now, tried at the arm's pose and home off the GUI thread."""
        try:
            settings = self.settings()
            scene = self.editor.scene(self.root / "scenes")
        except KinTeachError as exc:
            self._edited_scene = None
            self.problem_label.setText(f"✘ {exc}")
            self.problem_label.setStyleSheet(ERROR_STYLE)
            self._update_buttons()
            return
        self._edited_scene = scene
        self.view.set_scene(scene)
        applied = self.engine.safety_checksum
        edited = safety_digest(scene.digest, cell_options(settings))
        self._unchanged = edited == applied
        self._update_buttons()
        self.checksum_label.setText(
            f"In force: {applied[:8]}" + ("" if edited == applied else f" · edited: {edited[:8]} (not applied yet)"))
        if self._preview_job is not None and self._preview_job.running:
            self._preview_again = True
            return
        model, options = self.session.model, cell_options(settings)
        poses = (("the arm's present pose", self.engine.status.q), ("home", model.home))

        def trial() -> list[tuple[str, float, tuple[str, str] | None]]:
            validator = PlanValidator(model, scene, options)
            out = []
            for where, q in poses:
                if q is not None:
                    gap, pair = validator.clearance_at(np.asarray(q, dtype=float))
                    out.append((where, gap, pair))
            return out

        self._preview_job = Job(trial, self)
        self._preview_job.finished.connect(lambda result, c=options.clearance_m: self._tried(result, c))
        self._preview_job.failed.connect(lambda message: self._say(f"Could not try the settings: {message}", ERROR_STYLE))
        self._preview_job.start()

    def _tried(self, result: list, clearance_m: float) -> None:
        lines, style = [], OK_STYLE
        for where, gap, pair in result:
            names = " and ".join(pair) if pair else "nothing"
            if pair is not None and gap < 0:
                lines.append(f"✘ At {where}, {names} would be {-gap * 1000:.1f} mm inside each other: move or resize "
                             "the obstacle.")
                style = ERROR_STYLE
            elif pair is not None and gap < clearance_m:
                lines.append(f"⚠ At {where}, {names} are {gap * 1000:.1f} mm apart, under the {clearance_m * 1000:.1f} mm "
                             "clearance: from there only moves away from each other pass a check.")
                style = WARN_STYLE if style is OK_STYLE else style
            elif pair is not None:
                lines.append(f"✔ At {where}, the closest pair is {names}, {gap * 1000:.1f} mm apart.")
        self.problem_label.setText("\n".join(lines))
        self.problem_label.setStyleSheet(style)
        if self._preview_again:
            self._preview_again = False
            self._try_edit()

    def _on_event(self, event: EngineEvent) -> None:
        if event.kind is EventKind.CELL_CHANGED and self._applying:
            self._applying = False
            self.revert()  # what is in force now, read back
            self._say(f"✔ Applied: every check now runs under safety settings {self.engine.safety_checksum[:8]}; "
                      "checks made before must be made again.", OK_STYLE)
        elif event.kind is EventKind.REFUSED and event.command == "cell":
            self._applying = False
            self._say(f"Saved to the workspace but not applied: {event.detail}. Apply again when the robot is idle.",
                      ERROR_STYLE)
            self._update_buttons()

    def _on_feed(self, batch) -> None:
        if len(batch.q):
            self.view.set_configuration(batch.q[-1])

    def _say(self, text: str, style: str) -> None:
        self.result_label.setText(text)
        self.result_label.setStyleSheet(style)

    def _update_buttons(self) -> None:
        status = self.engine.status
        idle = status.state is EngineState.IDLE and not status.recording
        self.apply_button.setEnabled(idle and not self._applying and self._edited_scene is not None
                                     and not self._unchanged)
        if self._unchanged:
            self.apply_button.setToolTip("These are the settings in force; change something to apply it")
        elif not idle:
            self.apply_button.setToolTip(f"The robot is {'recording' if status.recording else status.state.value}; "
                                         "settings apply only while it is idle")
        else:
            self.apply_button.setToolTip("Store these settings in the workspace and check every motion under them from "
                                         "now on (earlier checks become void)")


def _yaml(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
