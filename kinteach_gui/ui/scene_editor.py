"""Edit a cell's scene: its name, the table, and the obstacles (add, remove, size, place, turn about z).

The editor works on the scene's YAML mapping (`Scene.source`), so what it saves is a scene file
like any other, read back by `robot.scene.scene_from_dict` with its checks. The tool is shown,
not edited (its shapes come from the tool's own scene file). Mesh obstacles keep their file;
they can be placed and removed.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (
    QDoubleSpinBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QListWidget,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

from kinteach_gui.robot.scene import MIN_TABLE_THICKNESS, Scene, scene_from_dict
from kinteach_gui.ui.tab_layout import note_label

#: A new obstacle of each kind: its dimensions [m], put in front of the robot on the table.
NEW_SHAPES = {
    "box": {"size": [0.2, 0.2, 0.2]},
    "cylinder": {"radius": 0.05, "length": 0.3},
    "sphere": {"radius": 0.05},
}
#: The spin boxes of each kind's dimensions: (key, index in a list or None, label).
DIMENSIONS = {
    "box": (("size", 0, "Size x"), ("size", 1, "Size y"), ("size", 2, "Size z")),
    "cylinder": (("radius", None, "Radius"), ("length", None, "Length (along z)")),
    "sphere": (("radius", None, "Radius"),),
    "mesh": (),
}
MAX_DIMENSION_M = 5.0
MAX_PLACE_M = 5.0


def _length_spin(low: float, high: float, value: float = 0.0, tip: str = "") -> QDoubleSpinBox:
    spin = QDoubleSpinBox()
    spin.setRange(low, high)
    spin.setDecimals(3)
    spin.setSingleStep(0.01)
    spin.setSuffix(" m")
    spin.setValue(value)
    spin.setKeyboardTracking(False)  # one edit per finished number, not one per keystroke
    spin.setToolTip(tip)
    return spin


class SceneEditor(QWidget):
    """The table and obstacles of one scene. ``edited`` fires on every change; `source` is the edited mapping."""

    edited = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._source: dict = {}
        self._filling = False
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)

        form = QFormLayout()
        self.name_edit = QLineEdit()
        self.name_edit.setToolTip("The scene's name, shown with recordings and in the status of every check")
        form.addRow("Name", self.name_edit)
        self.tool_label = note_label()
        form.addRow("Tool", self.tool_label)
        layout.addLayout(form)

        table_box = QGroupBox("Table")
        t = QFormLayout(table_box)
        self.table_x = _length_spin(0.1, MAX_DIMENSION_M, tip="The table's length along world x [m]")
        self.table_y = _length_spin(0.1, MAX_DIMENSION_M, tip="The table's length along world y [m]")
        self.table_thickness = _length_spin(MIN_TABLE_THICKNESS, 1.0,
                                            tip=f"The table's thickness [m], at least {MIN_TABLE_THICKNESS} m (thin "
                                                "geoms let fast links pass through in simulation)")
        self.table_top = _length_spin(-1.0, 1.0, tip="Height of the table's top in the world frame [m]")
        size_row = QHBoxLayout()
        size_row.addWidget(self.table_x)
        size_row.addWidget(QLabel("×"))
        size_row.addWidget(self.table_y)
        t.addRow("Size x × y", size_row)
        t.addRow("Thickness", self.table_thickness)
        t.addRow("Top at z", self.table_top)
        layout.addWidget(table_box)

        obstacles_box = QGroupBox("Obstacles")
        o = QVBoxLayout(obstacles_box)
        self.obstacle_list = QListWidget()
        self.obstacle_list.setMinimumHeight(70)
        self.obstacle_list.setToolTip("Everything in the cell the robot and its tool must keep clear of")
        o.addWidget(self.obstacle_list)
        buttons = QHBoxLayout()
        self.add_buttons = {}
        for kind in NEW_SHAPES:
            button = QPushButton(f"+ {kind.capitalize()}")
            button.setToolTip(f"Add a {kind} obstacle in front of the robot; then size and place it below")
            button.clicked.connect(lambda _=False, k=kind: self.add_obstacle(k))
            buttons.addWidget(button)
            self.add_buttons[kind] = button
        self.remove_button = QPushButton("Remove")
        self.remove_button.setToolTip("Remove the selected obstacle")
        self.remove_button.clicked.connect(self.remove_obstacle)
        buttons.addWidget(self.remove_button)
        o.addLayout(buttons)

        self.obstacle_form = QFormLayout()
        self.obstacle_name = QLineEdit()
        self.obstacle_name.setToolTip("The obstacle's name, used in every message about it (unique in the scene)")
        self.obstacle_form.addRow("Name", self.obstacle_name)
        self.obstacle_kind = QLabel("")
        self.obstacle_form.addRow("Shape", self.obstacle_kind)
        self.dimension_spins: list[tuple[QLabel, QDoubleSpinBox]] = []
        for _ in range(3):
            label, spin = QLabel(""), _length_spin(0.001, MAX_DIMENSION_M)
            self.obstacle_form.addRow(label, spin)
            self.dimension_spins.append((label, spin))
        self.place_spins = [_length_spin(-MAX_PLACE_M, MAX_PLACE_M, tip=f"The obstacle's centre: world {axis} [m]")
                            for axis in "xyz"]
        place_row = QHBoxLayout()
        for spin in self.place_spins:
            place_row.addWidget(spin)
        self.obstacle_form.addRow("Centre", place_row)
        self.yaw_spin = QDoubleSpinBox()
        self.yaw_spin.setRange(-180.0, 180.0)
        self.yaw_spin.setDecimals(1)
        self.yaw_spin.setSuffix(" °")
        self.yaw_spin.setKeyboardTracking(False)
        self.yaw_spin.setToolTip("The obstacle's turn about the world z axis [°] (roll and pitch are kept from the file)")
        self.obstacle_form.addRow("Turn about z", self.yaw_spin)
        o.addLayout(self.obstacle_form)
        layout.addWidget(obstacles_box)

        for spin in (self.table_x, self.table_y, self.table_thickness, self.table_top, *self.place_spins, self.yaw_spin,
                     *(s for _, s in self.dimension_spins)):
            spin.valueChanged.connect(self._changed)
        self.name_edit.textEdited.connect(self._changed)
        self.obstacle_name.textEdited.connect(self._changed)
        self.obstacle_list.currentRowChanged.connect(self._show_obstacle)

    # ----------------------------------------------------------------- API
    def load(self, scene: Scene, base_dir: Path | None) -> None:
        """Edit a copy of ``scene``; its mesh files are found from ``base_dir`` (made absolute, so the copy can be
        saved anywhere)."""
        source = copy.deepcopy(scene.source)
        for item in source.get("obstacles", []) or []:
            if isinstance(item, dict) and item.get("type") == "mesh" and base_dir is not None:
                path = Path(str(item["file"]))
                item["file"] = str(path if path.is_absolute() else (base_dir / path).resolve())
        source.setdefault("obstacles", [])
        self._source = source
        self._filling = True
        try:
            self.name_edit.setText(str(source.get("name", "scene")))
            tcp = scene.flange_T_tcp[:3, 3]
            self.tool_label.setText(f"{scene.tool_name}: {len(scene.tool_shapes)} shape(s), TCP "
                                    f"{float((tcp @ tcp) ** 0.5) * 1000:.0f} mm from the flange (its scene file sets it)")
            table = source["table"]
            size = table["size"]
            self.table_x.setValue(float(size[0]))
            self.table_y.setValue(float(size[1]))
            self.table_thickness.setValue(float(table.get("thickness", 0.1)))
            self.table_top.setValue(float(table.get("top", 0.0)))
        finally:
            self._filling = False
        self._refill_list(0)

    def source(self) -> dict:
        """The edited scene as a scene file's mapping (a copy)."""
        return copy.deepcopy(self._source)

    def scene(self, base_dir: Path | None = None) -> Scene:
        """The edited scene, checked (`InputError` names the field)."""
        return scene_from_dict(self.source(), base_dir)

    def add_obstacle(self, kind: str) -> None:
        """A new ``kind`` obstacle (box, cylinder, sphere), selected for sizing and placing."""
        taken = {str(o.get("name")) for o in self._source["obstacles"]} | {"table"}
        number = next(n for n in range(1, 10_000) if f"{kind} {n}" not in taken)
        shape = NEW_SHAPES[kind]
        height = {"box": lambda: shape["size"][2], "cylinder": lambda: shape["length"],
                  "sphere": lambda: 2 * shape["radius"]}[kind]()
        top = float(self._source["table"].get("top", 0.0))
        self._source["obstacles"].append({"name": f"{kind} {number}", "type": kind, **copy.deepcopy(NEW_SHAPES[kind]),
                                          "xyz": [0.45, 0.0, round(top + height / 2, 4)], "rpy": [0.0, 0.0, 0.0]})
        self._refill_list(len(self._source["obstacles"]) - 1)
        self.edited.emit()

    def remove_obstacle(self) -> None:
        row = self.obstacle_list.currentRow()
        if 0 <= row < len(self._source["obstacles"]):
            del self._source["obstacles"][row]
            self._refill_list(min(row, len(self._source["obstacles"]) - 1))
            self.edited.emit()

    # ------------------------------------------------------------ internal
    def _refill_list(self, row: int) -> None:
        self.obstacle_list.blockSignals(True)
        self.obstacle_list.clear()
        for item in self._source["obstacles"]:
            self.obstacle_list.addItem(f"{item.get('name', '?')} ({item.get('type', '?')})")
        self.obstacle_list.blockSignals(False)
        self.obstacle_list.setCurrentRow(row)
        self._show_obstacle(self.obstacle_list.currentRow())

    def _show_obstacle(self, row: int) -> None:
        obstacles = self._source.get("obstacles", [])
        item = obstacles[row] if 0 <= row < len(obstacles) else None
        self.remove_button.setEnabled(item is not None)
        for widget in (self.obstacle_name, self.yaw_spin, *self.place_spins):
            widget.setEnabled(item is not None)
        self._filling = True
        try:
            kind = item.get("type") if item else None
            self.obstacle_name.setText(str(item.get("name", "")) if item else "")
            self.obstacle_kind.setText("" if item is None else
                                       f"mesh {Path(str(item['file'])).name} (its convex hull)" if kind == "mesh" else kind)
            dims = DIMENSIONS.get(kind, ())
            for k, (label, spin) in enumerate(self.dimension_spins):
                shown = k < len(dims)
                label.setVisible(shown)
                spin.setVisible(shown)
                if shown:
                    key, index, text = dims[k]
                    label.setText(text)
                    spin.setToolTip(f"{text} of the {kind} [m]")
                    value = item[key][index] if index is not None else item[key]
                    spin.setValue(float(value))
            xyz = item.get("xyz", [0, 0, 0]) if item else [0, 0, 0]
            for spin, value in zip(self.place_spins, xyz, strict=True):
                spin.setValue(float(value))
            rpy = item.get("rpy", [0, 0, 0]) if item else [0, 0, 0]
            self.yaw_spin.setValue(math.degrees(float(rpy[2])))
        finally:
            self._filling = False

    def _changed(self, *_: object) -> None:
        if self._filling:
            return
        source = self._source
        source["name"] = self.name_edit.text().strip() or "scene"
        table = source["table"]
        table["size"] = [self.table_x.value(), self.table_y.value()]
        table["thickness"] = self.table_thickness.value()
        table["top"] = self.table_top.value()
        row = self.obstacle_list.currentRow()
        if 0 <= row < len(source["obstacles"]):
            item = source["obstacles"][row]
            item["name"] = self.obstacle_name.text().strip() or f"obstacle {row + 1}"
            for k, (key, index, _) in enumerate(DIMENSIONS.get(item.get("type"), ())):
                value = self.dimension_spins[k][1].value()
                if index is None:
                    item[key] = value
                else:
                    item[key] = [float(v) for v in item[key]]
                    item[key][index] = value
            item["xyz"] = [spin.value() for spin in self.place_spins]
            rpy = [float(v) for v in item.get("rpy", [0, 0, 0])]
            item["rpy"] = [rpy[0], rpy[1], math.radians(self.yaw_spin.value())]
            list_item = self.obstacle_list.item(row)
            list_item.setText(f"{item['name']} ({item.get('type', '?')})")
        self.edited.emit()
