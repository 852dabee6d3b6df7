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

from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.core.roles import Permission
from kinteach_gui.engine.cell import cell_options
from kinteach_gui.engine.events import EngineEvent, EventKind
from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.scene import Scene, default_scene, load_scene
from kinteach_gui.robot.validation import PlanValidator, ValidationOptions, safety_digest
from kinteach_gui.storage.atomic import atomic_write_bytes, atomic_write_text
from kinteach_gui.storage.cell_settings import (
    RANGES,
    CellSettings,
    check_scene_name,
    read_cell_settings,
    write_cell_settings,
)
from kinteach_gui.ui.fields import number_spin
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
        self._generation = 0  # counts edits: a trial's result is shown only for the edit it tried
        self._trial_ok = False  # the last trial passed (the arm does not stand inside the edited scene)
        self._loaded_file: str | None = None  # the scenes/ file the editor started from
        self._in_force: dict[QDoubleSpinBox, tuple[float, float]] = {}  # spin → (its value shown, the exact one)
        self._applying = False
        self._frame = 0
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
        self.clearance = number_spin(low * 1000, high * 1000, 1, " mm",
                               "Gap every pair that must not touch keeps: robot links, tool, table and obstacles [mm] "
                               "(covers model and tracking error)")
        low, high = RANGES["joint_margin_rad"]
        self.joint_margin = number_spin(np.degrees(low), np.degrees(high), 2, " °",
                                  "Distance every motion keeps inside each joint's position limits [°]")
        low, high = RANGES["speed_limit"]
        self.speed_limit = number_spin(low * 100, high * 100, 0, " %",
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
        self.origin_label = note_label(style=WARN_STYLE)
        self.origin_label.hide()
        self.problem_label = note_label()
        self.result_label = note_label()
        a.addWidget(self.checksum_label)
        a.addWidget(self.origin_label)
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
        """Show the settings in force: the engine's scene and options, and where that scene is stored."""
        options: ValidationOptions = self.engine.gate_options
        scene = self.engine.scene
        try:
            stored = read_cell_settings(self.root)
        except KinTeachError as exc:  # connecting would have failed; keep the screen usable anyway
            stored = CellSettings()
            self._say(str(exc), ERROR_STYLE)
        self._in_force = {}
        for spin, value, exact in ((self.clearance, options.clearance_m * 1000, options.clearance_m),
                                   (self.joint_margin, float(np.degrees(options.joint_margin_rad)), options.joint_margin_rad),
                                   (self.speed_limit, options.speed_limit * 100, options.speed_limit)):
            spin.blockSignals(True)
            spin.setValue(value)
            spin.blockSignals(False)
            self._in_force[spin] = (spin.value(), exact)
        self._loaded_file, base, note = self._origin(scene, stored)
        self._refill_scenes(self._loaded_file or DEFAULT_SCENE)
        self.file_edit.setText(self._loaded_file or self._unused_name())
        self.origin_label.setText(note)
        self.origin_label.setVisible(bool(note))
        self.editor.load(scene, base)
        self._timer.stop()
        self._try_edit()

    @Slot()
    def apply(self) -> None:
        """Save the edited settings to the workspace and hand them to the engine.

        The scene file is written first, then ``safety.yaml``; when the second write fails the scene
        file is put back as it was, so the workspace never holds new scene and old limits. A file of
        another name is never replaced: to change a stored scene, start from it.
        """
        try:
            self.engine.identity.require(Permission.SAFETY)  # before anything is written, not only in the engine
            settings = self.settings()
            folder = self.root / "scenes"
            scene_path = folder / settings.scene
            if scene_path.exists() and settings.scene != self._loaded_file:
                raise InputError(f"scenes/{settings.scene} exists already; choose another name to save as, or start "
                                 "from it to change it")
            self.editor.scene(folder)  # every field checked before anything is written
        except KinTeachError as exc:
            self._say(f"Not applied: {exc}", ERROR_STYLE)
            return
        before = scene_path.read_bytes() if scene_path.exists() else None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(scene_path, "# KinTeach scene (metres, radians), saved on the Settings tab\n"
                              + _yaml(self.editor.source(folder)))
            scene = load_scene(scene_path)  # exactly what is stored is what the gate checks under
            write_cell_settings(self.root, settings)
        except (KinTeachError, OSError) as exc:
            self._say(f"Nothing was changed: {exc}{self._put_back(scene_path, before)}", ERROR_STYLE)
            return
        self._loaded_file = settings.scene
        try:
            self._applying = True
            self.engine.apply_cell(scene, cell_options(settings))
        except KinTeachError as exc:
            self._applying = False
            self._say(f"Saved to the workspace (safety.yaml, scenes/{settings.scene}) but not applied: {exc}", ERROR_STYLE)
            return
        self._say(f"Saved to {self.root.name}/safety.yaml and scenes/{settings.scene}; applying…", WARN_STYLE)
        self._update_buttons()

    # ------------------------------------------------------------ internal
    @staticmethod
    def _put_back(path: Path, before: bytes | None) -> str:
        """Restore ``path`` to ``before`` (None: it did not exist); a note when even that fails."""
        try:
            if before is None:
                path.unlink(missing_ok=True)
            else:
                atomic_write_bytes(path, before)
        except OSError as exc:
            return f"; and scenes/{path.name} could not be put back ({exc.strerror or exc}): check it"
        return ""

    def _origin(self, scene: Scene, stored: CellSettings) -> tuple[str | None, Path, str]:
        """Where the scene in force comes from: (its file in scenes/ or None, the folder its meshes are named from,
        a note when it is not the cell's stored scene)."""
        if stored.scene is not None:
            path = self.root / "scenes" / stored.scene
            try:
                if path.is_file() and load_scene(path).digest == scene.digest:
                    return stored.scene, path.parent, ""
            except KinTeachError:
                pass
        elif scene.digest == default_scene().digest:
            return None, resource_path("scenes", "default.yaml").parent, ""
        chosen = self.session.connection.scene
        where = f"the scene chosen on the connect screen ({chosen})" if chosen else "not the one the workspace stores"
        return None, Path(chosen).parent if chosen else self.root / "scenes", (
            f"In force now: {where}. Save and apply stores it as this cell's scene under a new name.")

    def _unused_name(self) -> str:
        folder = self.root / "scenes"
        stem = NEW_SCENE_FILE.removesuffix(".yaml")
        names = [NEW_SCENE_FILE] + [f"{stem} {n}.yaml" for n in range(2, 1000)]
        return next(n for n in names if not (folder / n).exists())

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
        self._loaded_file = name or None
        self.file_edit.setText(name or self._unused_name())
        self._edited()

    def _edited(self, *_: object) -> None:
        self._generation += 1  # a trial still running is of an older edit
        self._trial_ok = False
        self._timer.start()
        self._update_buttons()

    def _try_edit(self) -> None:
        """The edited settings: checked field by field now, tried at the arm's pose and home off the GUI thread."""
        self._generation += 1
        generation = self._generation
        self._trial_ok = False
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
            self._preview_again = True  # tried when the running one ends (one trial at a time: they are CPU-bound)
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
        self._preview_job.finished.connect(lambda result: self._tried(result, options.clearance_m, generation))
        self._preview_job.failed.connect(lambda message: self._trial_failed(message, generation))
        self._preview_job.start()

    def _trial_failed(self, message: str, generation: int) -> None:
        if generation == self._generation:
            self.problem_label.setText(f"✘ Could not try the settings: {message}")
            self.problem_label.setStyleSheet(ERROR_STYLE)
        self._next_trial()

    def _next_trial(self) -> None:
        if self._preview_again:
            self._preview_again = False
            self._try_edit()

    def _tried(self, result: list, clearance_m: float, generation: int) -> None:
        if generation != self._generation:  # an edit came after it: its own trial follows
            self._next_trial()
            return
        lines, style, inside = [], OK_STYLE, False
        for where, gap, pair in result:
            names = " and ".join(pair) if pair else "nothing"
            if pair is not None and gap < 0:
                lines.append(f"✘ At {where}, {names} would be {-gap * 1000:.1f} mm inside each other: move or resize "
                             "the obstacle.")
                style = ERROR_STYLE
                inside = inside or where.startswith("the arm's")
            elif pair is not None and gap < clearance_m:
                lines.append(f"⚠ At {where}, {names} are {gap * 1000:.1f} mm apart, under the {clearance_m * 1000:.1f} mm "
                             "clearance: from there only moves away from each other pass a check.")
                style = WARN_STYLE if style is OK_STYLE else style
            elif pair is not None:
                lines.append(f"✔ At {where}, the closest pair is {names}, {gap * 1000:.1f} mm apart.")
        self.problem_label.setText("\n".join(lines))
        self.problem_label.setStyleSheet(style)
        self._trial_ok = not inside  # an arm inside the new scene: the simulation would push it out, with no plan
        self._update_buttons()
        self._next_trial()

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
        # Only while shown, at 10 Hz: the preview redraws the whole cell, and the GUI thread also beats the heartbeat.
        self._frame = (self._frame + 1) % 3
        if self._frame == 0 and batch.status.q is not None and self.isVisible():
            self.view.set_configuration(batch.status.q)

    def showEvent(self, event) -> None:  # noqa: N802 (Qt override)
        super().showEvent(event)
        if self.engine.status.q is not None:
            self.view.set_configuration(self.engine.status.q)

    def _say(self, text: str, style: str) -> None:
        self.result_label.setText(text)
        self.result_label.setStyleSheet(style)

    def _update_buttons(self) -> None:
        status = self.engine.status
        idle = status.state is EngineState.IDLE and not status.recording
        self.apply_button.setEnabled(idle and not self._applying and self._edited_scene is not None
                                     and not self._unchanged and self._trial_ok)
        if self._edited_scene is not None and not self._unchanged and not self._trial_ok:
            self.apply_button.setToolTip("The edited settings are being tried, or the arm stands inside the edited "
                                         "scene (see above)")
        elif self._unchanged:
            self.apply_button.setToolTip("These are the settings in force; change something to apply it")
        elif not idle:
            self.apply_button.setToolTip(f"The robot is {'recording' if status.recording else status.state.value}; "
                                         "settings apply only while it is idle")
        else:
            self.apply_button.setToolTip("Store these settings in the workspace and check every motion under them from "
                                         "now on (earlier checks become void)")


def _yaml(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
