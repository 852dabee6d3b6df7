"""The Motions tab: the motion library — each motion with its versions (formulation, parent, origin),
rename, delete to the trash with undo, export and import, and two versions compared on one plot."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt, Slot
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import (
    QAbstractItemView,
    QFileDialog,
    QGridLayout,
    QGroupBox,
    QInputDialog,
    QPushButton,
    QTreeWidget,
    QTreeWidgetItem,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.core.errors import InputError, KinTeachError
from kinteach_gui.core.roles import Permission
from kinteach_gui.storage.approvals import approval, approve
from kinteach_gui.storage.motion_file import MotionFile, load_motion
from kinteach_gui.storage.workspace import EntryKind, LibraryEntry
from kinteach_gui.teaching.learning import replay_motion
from kinteach_gui.ui.access import denied
from kinteach_gui.ui.plots import make_plot, pen
from kinteach_gui.ui.session import Session
from kinteach_gui.ui.tab_layout import lay_out_tab, note_label
from kinteach_gui.ui.trash_undo import UndoableDelete

log = logging.getLogger(__name__)

ERROR_STYLE = "color: #b3261e;"
COLUMNS = ("Motion / version", "Formulation", "Parent", "Created", "Duration [s]", "Demonstration")
PATH_ROLE = Qt.ItemDataRole.UserRole


class LibraryTab(QWidget):
    """Every motion of the workspace for this robot, by name, with its versions."""

    def __init__(self, session: Session, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self._select_after: Path | None = None
        self._build()
        session.libraryChanged.connect(self.refresh)
        self.refresh()

    # -------------------------------------------------------------- layout
    def _build(self) -> None:
        controls = QVBoxLayout()
        box = QGroupBox("Motions and their versions")
        v = QVBoxLayout(box)
        self.tree = QTreeWidget()
        self.tree.setObjectName("motionTree")
        self.tree.setHeaderLabels(list(COLUMNS))
        self.tree.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.tree.setToolTip("Select a version (or a motion); select two versions (Ctrl+click) to compare them")
        self.tree.setMinimumHeight(220)
        self.tree.itemSelectionChanged.connect(self._selection_changed)
        v.addWidget(self.tree, 1)
        grid = QGridLayout()
        self.rename_button = QPushButton("Rename…")
        self.delete_button = QPushButton("Delete")
        self.undo_button = QPushButton("Undo delete")
        self.export_button = QPushButton("Export…")
        self.import_button = QPushButton("Import…")
        self.compare_button = QPushButton("Compare the two")
        self.approve_button = QPushButton("Approve for operators")
        self.approve_button.setObjectName("approveVersion")
        self.approve_button.setEnabled(False)
        tips = {self.approve_button: "Release the selected version, exactly as it is, for operators: they run approved "
                                     "versions only",self.rename_button: "Rename the motion (all its versions)",
                self.delete_button: "Move the selected version, or the whole motion, to the trash (Undo brings it back)",
                self.export_button: "Save a copy of the selected version as a motion file elsewhere",
                self.import_button: "Add a motion file from elsewhere as a new version (checked like any)",
                self.compare_button: "Plot the two selected versions, each run to its own start and goal, and their difference"}
        for i, (button, slot) in enumerate(((self.rename_button, self._rename), (self.delete_button, self.delete_selected),
                                            (self.undo_button, self.undo_delete), (self.export_button, self._export),
                                            (self.import_button, self._import), (self.compare_button, self.compare_selected),
                                            (self.approve_button, self.approve_selected))):
            button.clicked.connect(slot)
            button.setToolTip(tips.get(button, "Bring back what was deleted last"))
            grid.addWidget(button, i // 3, i % 3)
        self.trash = UndoableDelete(self.session.workspace, self.undo_button)
        v.addLayout(grid)
        self.message = note_label(style="")
        self.message.setObjectName("libraryMessage")
        v.addWidget(self.message)
        self.details = note_label()
        self.details.setObjectName("versionDetails")
        v.addWidget(self.details)
        controls.addWidget(box, 1)

        self.compare_plot = make_plot("Two versions: first (solid), second (dashed)", "value")
        self.difference_plot = make_plot("Second − first", "difference", "mrad")
        lay_out_tab(self, controls, [self.compare_plot, self.difference_plot], [380, 260], (420, 640))
        self._selection_changed()

    # ------------------------------------------------------------- listing
    @Slot()
    def refresh(self) -> None:
        """The library as the session's last scan found it, for this robot."""
        robot = self.session.model.id
        motions: dict[str, list[LibraryEntry]] = {}
        for entry in self.session.entries:
            if entry.kind is EntryKind.MOTION and entry.summary.get("robot") in (None, robot):
                motions.setdefault(entry.path.parent.name, []).append(entry)
        selected = [self._select_after] if self._select_after is not None else self.selected_paths()
        self._select_after = None
        self.tree.blockSignals(True)
        self.tree.clear()
        for name in sorted(motions, key=str.lower):
            top = QTreeWidgetItem([name])
            top.setData(0, PATH_ROLE, str(self.session.workspace.motions / name))
            self.tree.addTopLevelItem(top)
            for entry in sorted(motions[name], key=lambda e: e.path.name):
                s = entry.summary
                if entry.damaged is not None:
                    child = QTreeWidgetItem([entry.path.stem, "damaged", "", "", "", entry.damaged])
                    for column in range(len(COLUMNS)):
                        child.setForeground(column, QBrush(QColor("#b3261e")))
                    child.setToolTip(5, entry.damaged)
                else:
                    parent = s.get("parent_version")
                    created = str(s.get("created", ""))[:16].replace("T", " ")  # to the minute, in UTC as stored
                    child = QTreeWidgetItem([f"v{s.get('version', 0):03d}", str(s.get("formulation", "")),
                                             "" if parent is None else f"v{parent:03d}", created,
                                             f"{s.get('duration', 0.0):.2f}", str(s.get("source", ""))])
                child.setData(0, PATH_ROLE, str(entry.path))
                top.addChild(child)
            top.setExpanded(True)
        self.tree.blockSignals(False)
        for column in range(len(COLUMNS)):
            self.tree.resizeColumnToContents(column)
        present = {item.data(0, PATH_ROLE) for item in self._items()}
        self.tree.blockSignals(True)  # one selection change below, not one per item
        for k, path in enumerate(p for p in selected if str(p) in present):  # (what was selected may have gone)
            self.select(Path(path), add=k > 0)
        self.tree.blockSignals(False)
        self._selection_changed()

    def _items(self) -> list[QTreeWidgetItem]:
        out = []
        for i in range(self.tree.topLevelItemCount()):
            top = self.tree.topLevelItem(i)
            out.append(top)
            out.extend(top.child(k) for k in range(top.childCount()))
        return out

    def select(self, path: Path, add: bool = False) -> None:
        """Select the version file or motion folder ``path`` (``add``: keep what is selected)."""
        if not add:
            self.tree.clearSelection()
        for item in self._items():
            if item.data(0, PATH_ROLE) == str(path):
                if not add:
                    self.tree.setCurrentItem(item)
                item.setSelected(True)
                return
        raise InputError(f"{path} is not in the motion library")

    def selected_paths(self) -> list[Path]:
        return [Path(item.data(0, PATH_ROLE)) for item in self.tree.selectedItems()]

    def _selected_versions(self) -> list[Path]:
        """The selected version files that read (a damaged one is listed, not used)."""
        damaged = {str(e.path) for e in self.session.entries if e.damaged is not None}
        return [p for p in self.selected_paths() if p.suffix == ".yaml" and str(p) not in damaged]

    @Slot()
    def _selection_changed(self) -> None:
        paths = self.selected_paths()
        versions = self._selected_versions()
        self.rename_button.setEnabled(len(paths) == 1)
        self.delete_button.setEnabled(len(paths) == 1)
        self.export_button.setEnabled(len(versions) == 1 and len(paths) == 1)
        self.compare_button.setEnabled(len(versions) == 2)
        self.approve_button.setEnabled(len(versions) == 1 and len(paths) == 1)
        self.details.setText("")
        if len(versions) == 1 and len(paths) == 1:
            try:
                m = load_motion(versions[0])
            except InputError as exc:
                self.details.setText(f"Cannot be read: {exc}")
                return
            parent = f", refined from v{m.parent_version:03d}" if m.parent_version is not None else ""
            notes = f" Notes: {m.notes}" if m.notes else ""
            self.details.setText(f"{m.name} v{m.version:03d}: {m.formulation}, {len(m.joint_names)} joints, "
                                 f"{m.duration:.2f} s{parent}; learned from {m.source_path or 'an unknown source'}, "
                                 f"created {m.created}.{notes}{self._approval_text(versions[0])}")
            self._plot([versions[0]])  # one version: its own run; a second one selected adds the comparison

    @staticmethod
    def _approval_text(path: Path) -> str:
        try:
            found = approval(path)
        except InputError as exc:
            return f" Approvals cannot be read: {exc}."
        return " Not approved for operators." if found is None else f" Approved for operators by {found.by} ({found.at})."

    # ------------------------------------------------------------- actions
    @Slot()
    def approve_selected(self) -> None:
        """Approve the one selected version for operators, as it is now (a programmer's right)."""
        versions = self._selected_versions()
        if len(versions) != 1:
            self._say("Select one version to approve.", error=True)
            return
        try:
            identity = self.session.engine.identity
            identity.require(Permission.APPROVE)
            approve(versions[0], identity.name)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not approved: {exc}", error=True)
            return
        self._say(f"{versions[0].parent.name} {versions[0].stem} is approved: operators can run it.")
        self.session.refresh_library()

    def _say(self, text: str, error: bool = False) -> None:
        self.message.setText(text)
        self.message.setStyleSheet(ERROR_STYLE if error else "")

    def _motion_of(self, path: Path) -> str:
        return path.name if path.is_dir() or path.suffix != ".yaml" else path.parent.name

    @Slot()
    def _rename(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.LEARN)) is not None:
            self._say(f"Not done: {why}.", error=True)
            return
        paths = self.selected_paths()
        if len(paths) != 1:
            self._say("Select one motion to rename.", error=True)
            return
        name, ok = QInputDialog.getText(self, "Rename motion", "New name (all its versions):", text=self._motion_of(paths[0]))
        if ok:
            self.rename_selected(name)

    def rename_selected(self, new_name: str) -> Path | None:
        old = self._motion_of(self.selected_paths()[0])
        try:
            folder = self.session.workspace.rename_motion(old, new_name)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not renamed: {exc}", error=True)
            self.session.refresh_library()
            return None
        self._say(f"Renamed {old!r} to {folder.name!r} (every version).")
        self._select_after = folder
        self.session.refresh_library()
        return folder

    @Slot()
    def delete_selected(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.LEARN)) is not None:
            self._say(f"Not done: {why}.", error=True)
            return
        paths = self.selected_paths()
        if len(paths) != 1:
            self._say("Select one version or motion to delete.", error=True)
            return
        path = paths[0]
        try:
            self.trash.delete(path)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not deleted: {exc}", error=True)
            return
        what = f"{path.parent.name} {path.stem}" if path.suffix == ".yaml" else f"the motion {path.name} (all its versions)"
        self._say(f"Moved {what} to the trash. Undo brings it back.")
        self.session.refresh_library()

    @Slot()
    def undo_delete(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.LEARN)) is not None:
            self._say(f"Not done: {why}.", error=True)
            return
        try:
            restored = self.trash.undo()
        except (KinTeachError, OSError) as exc:
            self._say(f"Not restored: {exc}", error=True)
            return
        if restored is None:
            return
        self._say(f"Restored {restored.parent.name + ' ' + restored.stem if restored.suffix == '.yaml' else restored.name}.")
        self._select_after = restored
        self.session.refresh_library()

    @Slot()
    def _export(self) -> None:
        versions = self._selected_versions()
        if len(versions) != 1:
            self._say("Select one version to export.", error=True)
            return
        suggested = Path.home() / f"{versions[0].parent.name} {versions[0].stem}.yaml"
        name, _ = QFileDialog.getSaveFileName(self, "Export a motion version", str(suggested), "Motion files (*.yaml)")
        if name:
            self.export_selected(Path(name))

    def export_selected(self, target: Path) -> Path | None:
        try:
            written = self.session.workspace.export_motion(self._selected_versions()[0], target)
        except (KinTeachError, OSError) as exc:
            self._say(f"Not exported: {exc}", error=True)
            return None
        self._say(f"Exported to {written}.")
        return written

    @Slot()
    def _import(self) -> None:
        if (why := denied(self.session.engine.identity, Permission.LEARN)) is not None:
            self._say(f"Not done: {why}.", error=True)
            return
        file, _ = QFileDialog.getOpenFileName(self, "Import a motion file", str(Path.home()), "Motion files (*.yaml *.yml)")
        if not file:
            return
        try:
            suggested = load_motion(file).name
        except KinTeachError as exc:
            self._say(f"Not imported: {exc}", error=True)
            return
        name, ok = QInputDialog.getText(self, "Import a motion file", "Store it as the motion:", text=suggested)
        if ok:
            self.import_file(Path(file), name)

    def import_file(self, source: Path, name: str | None = None) -> Path | None:
        """Store the motion file ``source`` as a new version of ``name`` (default: the name in the file)."""
        try:
            stored = self.session.workspace.import_motion(source, name)
            robot = load_motion(stored).robot
        except (KinTeachError, OSError) as exc:
            self._say(f"Not imported: {exc}", error=True)
            return None
        other = f" It is for the {robot}: it is listed when connected to that robot." if robot not in (None, self.session.model.id) else ""
        self._say(f"Imported {source.name} as {stored.parent.name} {stored.stem}.{other}")
        self._select_after = stored
        self.session.refresh_library()
        return stored

    @Slot()
    def compare_selected(self) -> None:
        """Both versions run to their own start and goal, on one plot; and their difference where both run."""
        versions = self._selected_versions()
        if len(versions) != 2:
            self._say("Select two versions to compare (Ctrl+click the second).", error=True)
            return
        motions = self._plot(versions)
        if motions is not None:
            labels = [f"{p.parent.name} {p.stem}" for p in versions]
            durations = [m.duration for m in motions]
            timing = ("" if abs(durations[0] - durations[1]) < 1e-6 else
                      f" They last {durations[0]:.2f} s and {durations[1]:.2f} s: the difference is taken at equal "
                      f"fractions of each, on the first one's time axis.")
            self._say(f"Comparing {labels[0]} (solid) with {labels[1]} (dashed); each runs to its own start and "
                      f"goal.{timing}")

    def _plot(self, versions: list[Path]) -> list[MotionFile] | None:
        """One version's run, or two and their difference; the motions drawn, or None (said why) when they
        cannot be drawn together.

        Two versions are compared at equal fractions of their own durations (a motion taught slower is the
        same path later). A Cartesian motion shows its position [m] and its orientation's quaternion; the
        difference is the position's [mm] and the angle between the two orientations [mrad].
        """
        try:
            motions = [load_motion(p) for p in versions]
            runs = [replay_motion(m) for m in motions]
        except KinTeachError as exc:
            self._say(f"Cannot draw it: {exc}", error=True)
            return None
        except Exception as exc:  # a defect, or memory: the tab stays usable and says so
            log.exception("replaying a motion version for the Motions tab")
            self._say(f"Cannot draw it: internal error ({type(exc).__name__}); details are in the log", error=True)
            return None
        shapes = {values.shape[1] for _, values in runs}
        cartesian = {m.formulation == "cartesian" for m in motions}
        if len(shapes) != 1 or len(cartesian) != 1 or len({m.joint_names for m in motions}) != 1:
            self._say("These versions do not describe the same values (one is Cartesian, or their joints differ); "
                      "compare versions of one kind", error=True)
            return None
        is_cartesian = cartesian == {True}
        names = ("x", "y", "z", "qw", "qx", "qy", "qz") if is_cartesian else motions[0].joint_names
        self.compare_plot.clear()
        self.difference_plot.clear()
        self.compare_plot.setLabel("left", "TCP position [m], quaternion" if is_cartesian else "q",
                                   units=None if is_cartesian else "rad")
        self.difference_plot.setLabel("left", "difference", units="mm, mrad" if is_cartesian else "mrad")
        t0, first = runs[0]
        for i, name in enumerate(names):
            self.compare_plot.plot(t0, first[:, i], pen=pen(i), name=name)
        if len(runs) == 2:
            t1, second = runs[1]
            for i in range(len(names)):
                self.compare_plot.plot(t1, second[:, i], pen=pen(i, dashed=True, width=2.2))
            at = np.column_stack([np.interp(t0 / t0[-1] * t1[-1], t1, second[:, i]) for i in range(len(names))])
            if is_cartesian:
                position = 1000.0 * (at[:, :3] - first[:, :3])
                dot = np.abs(np.sum(at[:, 3:] / np.linalg.norm(at[:, 3:], axis=1, keepdims=True) * first[:, 3:], axis=1))
                curves = [*position.T, 1000.0 * 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))]  # sign of q does not matter
                labels = ("x", "y", "z", "angle")
            else:
                curves, labels = list(1000.0 * (at - first).T), names
            for i, (curve, label) in enumerate(zip(curves, labels, strict=True)):
                self.difference_plot.plot(t0, curve, pen=pen(i), name=label)
        return motions
