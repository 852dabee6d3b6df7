"""Edit a cell's scene: its name, the table, and the obstacles (add, remove, size, place, turn about z).

The editor works on the scene's YAML mapping (`Scene.source`), so what it saves is a scene file
like any other, read back by `robot.scene.scene_from_dict` with its checks. An edit writes only
the value that was edited: what the spin boxes show is rounded to their decimals, and a value
nobody touched stays exactly as it was in the file. The tool is shown, not edited (its shapes come
from the tool's own scene file). Mesh obstacles keep their file; they can be placed and removed.
"""

from __future__ import annotations

import copy
import math
import os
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

from kinteach_gui.robot.scene import MAX_SCENE_VALUE, MIN_TABLE_THICKNESS, Scene, scene_from_dict
from kinteach_gui.ui.fields import number_spin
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
MAX_DIMENSION_M = MAX_SCENE_VALUE
MAX_PLACE_M = MAX_SCENE_VALUE
#: A TCP further than this from the flange [m] is a typing mistake, not a tool.
MAX_TCP_M = 1.0


def _length_spin(low: float, high: float, tip: str = "") -> QDoubleSpinBox:
    return number_spin(low, high, 4, " m", tip, step=0.01)


class SceneEditor(QWidget):
    """The table, the tool's TCP and the obstacles of one scene. ``edited`` fires on every change; `source` is the edited mapping."""

    edited = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._source: dict = {}
        self.base_dir: Path | None = None  # the folder the scene's mesh files are named from
        self._filling = False
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)

        form = QFormLayout()
        self.name_edit = QLineEdit()
        self.name_edit.setToolTip("The scene's name, shown with recordings and in the status of every check")
        form.addRow("Name", self.name_edit)
        layout.addLayout(form)

        tool_box = QGroupBox("Tool")
        k = QFormLayout(tool_box)
        self.tool_label = note_label()
        k.addRow(self.tool_label)
        self.tcp_spins = [_length_spin(-MAX_TCP_M, MAX_TCP_M, tip=f"Where the tool centre point is from the flange: "
                                       f"flange {axis} [m] (z points out of the flange)") for axis in "xyz"]
        tcp_row = QHBoxLayout()
        for spin in self.tcp_spins:
            tcp_row.addWidget(spin)
        k.addRow("TCP from the flange", tcp_row)
        layout.addWidget(tool_box)

        table_box = QGroupBox("Table")
        t = QFormLayout(table_box)
        self.table_x = _length_spin(0.001, MAX_DIMENSION_M, tip="The table's length along world x [m]")
        self.table_y = _length_spin(0.001, MAX_DIMENSION_M, tip="The table's length along world y [m]")
        self.table_thickness = _length_spin(MIN_TABLE_THICKNESS, MAX_DIMENSION_M,
                                            tip=f"The table's thickness [m], at least {MIN_TABLE_THICKNESS} m (thin "
                                                "geoms let fast links pass through in simulation)")
        self.table_top = _length_spin(-MAX_PLACE_M, MAX_PLACE_M, tip="Height of the table's top in the world frame [m]")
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
        self.yaw_spin = number_spin(-1e5, 1e5, 1, " °", "The obstacle's turn about the world z axis [°] (roll and "
                                    "pitch are kept from the file)")
        self.obstacle_form.addRow("Turn about z", self.yaw_spin)
        o.addLayout(self.obstacle_form)
        layout.addWidget(obstacles_box)

        # Each control writes its own value, and only when it is edited (see the module's docstring).
        self.name_edit.textEdited.connect(lambda text: self._write(None, ("name",), text.strip() or "scene"))
        for spin, path in ((self.table_x, ("size", 0)), (self.table_y, ("size", 1)),
                           (self.table_thickness, ("thickness",)), (self.table_top, ("top",))):
            spin.valueChanged.connect(lambda value, p=path: self._write("table", p, value))
        self.obstacle_name.textEdited.connect(lambda text: self._write_obstacle(("name",), text.strip()))
        for i, spin in enumerate(self.place_spins):
            spin.valueChanged.connect(lambda value, i=i: self._write_obstacle(("xyz", i), value))
        self.yaw_spin.valueChanged.connect(lambda value: self._write_obstacle(("rpy", 2), math.radians(value)))
        for k, (_, spin) in enumerate(self.dimension_spins):
            spin.valueChanged.connect(lambda value, k=k: self._write_dimension(k, value))
        self.obstacle_list.currentRowChanged.connect(self._show_obstacle)
        for i, spin in enumerate(self.tcp_spins):
            spin.valueChanged.connect(lambda value, i=i: self._write_tcp(i, value))

    # ----------------------------------------------------------------- API
    def load(self, scene: Scene, base_dir: Path | None) -> None:
        """Edit a copy of ``scene``, whose mesh files are named relative to ``base_dir``."""
        source = copy.deepcopy(scene.source)
        self.base_dir = base_dir
        self._source = source
        self._filling = True
        try:
            self.name_edit.setText(str(source.get("name", "scene")))
            tcp = scene.flange_T_tcp[:3, 3]
            self.tool_label.setText(f"{scene.tool_name}: {len(scene.tool_shapes)} shape(s) (from its scene file); "
                                    f"the TCP {float((tcp @ tcp) ** 0.5) * 1000:.0f} mm from the flange")
            for spin, value in zip(self.tcp_spins, tcp, strict=True):
                spin.setValue(float(value))
            table = source["table"]
            size = table["size"]
            self.table_x.setValue(float(size[0]))
            self.table_y.setValue(float(size[1]))
            self.table_thickness.setValue(float(table.get("thickness", 0.1)))
            self.table_top.setValue(float(table.get("top", 0.0)))
        finally:
            self._filling = False
        self._refill_list(0)

    def source(self, folder: Path | None = None) -> dict:
        """The edited scene as a scene file's mapping (a copy); with ``folder``, its mesh files named relative to
        ``folder`` (where it is to be saved) instead of the folder it was loaded from."""
        source = copy.deepcopy(self._source)
        if folder is not None and self.base_dir is not None:
            tool = source.get("tool") if isinstance(source.get("tool"), dict) else {}
            for item in [*(source.get("obstacles") or []), *(tool.get("shapes") or [])]:
                if isinstance(item, dict) and item.get("type") == "mesh" and "file" in item:
                    path = Path(str(item["file"]))
                    path = path if path.is_absolute() else (self.base_dir / path).resolve()
                    item["file"] = os.path.relpath(path, Path(folder).resolve())
        return source

    def scene(self, folder: Path | None = None) -> Scene:
        """The edited scene, checked (`InputError` names the field); as it would be saved in ``folder``."""
        return scene_from_dict(self.source(folder), folder if folder is not None else self.base_dir)

    def _obstacles(self) -> list:
        return self._source.get("obstacles") or []

    def add_obstacle(self, kind: str) -> None:
        """A new ``kind`` obstacle (box, cylinder, sphere), selected for sizing and placing."""
        taken = {str(o.get("name")) for o in self._obstacles()} | {"table"}
        number = next(n for n in range(1, 10_000) if f"{kind} {n}" not in taken)
        shape = NEW_SHAPES[kind]
        height = {"box": lambda: shape["size"][2], "cylinder": lambda: shape["length"],
                  "sphere": lambda: 2 * shape["radius"]}[kind]()
        top = float(self._source["table"].get("top", 0.0))
        self._source["obstacles"] = self._obstacles()
        self._source["obstacles"].append({"name": f"{kind} {number}", "type": kind, **copy.deepcopy(NEW_SHAPES[kind]),
                                          "xyz": [0.45, 0.0, round(top + height / 2, 4)], "rpy": [0.0, 0.0, 0.0]})
        self._refill_list(len(self._obstacles()) - 1)
        self.edited.emit()

    def remove_obstacle(self) -> None:
        row = self.obstacle_list.currentRow()
        if 0 <= row < len(self._obstacles()):
            del self._source["obstacles"][row]
            self._refill_list(min(row, len(self._obstacles()) - 1))
            self.edited.emit()

    # ------------------------------------------------------------ internal
    def _refill_list(self, row: int) -> None:
        self.obstacle_list.blockSignals(True)
        self.obstacle_list.clear()
        for item in self._obstacles():
            self.obstacle_list.addItem(f"{item.get('name', '?')} ({item.get('type', '?')})")
        self.obstacle_list.blockSignals(False)
        self.obstacle_list.setCurrentRow(row)
        self._show_obstacle(self.obstacle_list.currentRow())

    def _show_obstacle(self, row: int) -> None:
        obstacles = self._obstacles()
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
            spring = item.get("spring") if item else None
            if isinstance(spring, dict):  # kept as the file has it: the editor does not change a spring
                self.obstacle_kind.setText(f"{self.obstacle_kind.text()}, on a {spring.get('stiffness', '?')} N/m spring")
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

    def _write(self, part: str | None, path: tuple, value) -> None:
        """Set ``path`` (a key, then a list index) of the scene's mapping or of its ``part`` ("table") to ``value``."""
        if self._filling:
            return
        target = self._source if part is None else self._source[part]
        _set(target, path, value)
        self.edited.emit()

    def _write_tcp(self, axis: int, value: float) -> None:
        """The TCP's position in the flange frame (its orientation stays the scene file's)."""
        if self._filling:
            return
        tool = self._source.setdefault("tool", {"name": "tool"})
        if not isinstance(tool, dict):
            return
        tcp = tool.setdefault("tcp", {})
        _set(tcp, ("xyz", axis), value)
        self.edited.emit()

    def _write_obstacle(self, path: tuple, value) -> None:
        row = self.obstacle_list.currentRow()
        if self._filling or not 0 <= row < len(self._obstacles()):
            return
        item = self._source["obstacles"][row]
        _set(item, path, value if path != ("name",) or value else f"obstacle {row + 1}")
        self.obstacle_list.item(row).setText(f"{item['name']} ({item.get('type', '?')})")
        self.edited.emit()

    def _write_dimension(self, k: int, value: float) -> None:
        row = self.obstacle_list.currentRow()
        if self._filling or not 0 <= row < len(self._obstacles()):
            return
        dims = DIMENSIONS.get(self._obstacles()[row].get("type"), ())
        if k < len(dims):
            key, index, _ = dims[k]
            self._write_obstacle((key,) if index is None else (key, index), value)


def _set(target: dict, path: tuple, value) -> None:
    """``target[key] = value`` or ``target[key][index] = value`` (a list of 3 made from what is there)."""
    key = path[0]
    if len(path) == 1:
        target[key] = value
        return
    default = {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}.get(key, [])
    values = list(target.get(key, default))
    values[path[1]] = value
    target[key] = values
