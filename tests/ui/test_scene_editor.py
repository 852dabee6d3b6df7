"""The scene editor writes back only what is edited: values its spin boxes cannot show stay as they were."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from kinteach_gui.robot.scene import default_scene, load_scene, scene_from_dict
from kinteach_gui.ui.scene_editor import SceneEditor


def _editor(qtbot, scene, base: Path | None = None) -> SceneEditor:
    editor = SceneEditor()
    qtbot.addWidget(editor)
    editor.load(scene, base)
    return editor


def test_an_edit_leaves_every_other_value_exactly_as_it_was(qtbot) -> None:
    source = dict(default_scene().source)
    source["table"] = {"size": [1.23456789, 1.0], "thickness": 0.1, "top": -1.2}
    source["obstacles"] = [{"name": "wall", "type": "box", "size": [6.0, 0.1, 2.0], "xyz": [0.12345678, -0.5, 1.0],
                            "rpy": [0.1, 0.2, 3.3]}]
    editor = _editor(qtbot, scene_from_dict(source))
    assert editor.scene().digest == scene_from_dict(source).digest  # loading changes nothing
    editor.name_edit.setText("renamed")
    editor.name_edit.textEdited.emit("renamed")
    edited = editor.source()
    assert edited["name"] == "renamed"
    assert edited["table"] == source["table"] and edited["obstacles"] == source["obstacles"]
    editor.place_spins[1].setValue(-0.25)  # one coordinate: only it changes
    wall = editor.source()["obstacles"][0]
    assert wall["xyz"] == [0.12345678, -0.25, 1.0] and wall["size"] == [6.0, 0.1, 2.0] and wall["rpy"][2] == 3.3
    editor.yaw_spin.setValue(90.0)
    assert editor.source()["obstacles"][0]["rpy"] == [0.1, 0.2, math.radians(90.0)]


def test_a_mesh_obstacle_keeps_its_file_and_is_named_from_where_the_scene_is_saved(qtbot, tmp_path: Path) -> None:
    cells = tmp_path / "cells"
    cells.mkdir()
    vertices = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.1) for z in (0, 0.1)])
    (cells / "fixture.stl").write_text("solid f\n" + "".join(
        f"facet normal 0 0 0\nouter loop\nvertex {a[0]} {a[1]} {a[2]}\nvertex {b[0]} {b[1]} {b[2]}\n"
        f"vertex {c[0]} {c[1]} {c[2]}\nendloop\nendfacet\n" for a, b, c in
        (vertices[[0, 1, 2]], vertices[[1, 3, 2]], vertices[[4, 5, 6]], vertices[[5, 7, 6]], vertices[[0, 4, 1]],
         vertices[[2, 6, 3]])) + "endsolid f\n")
    source = dict(default_scene().source, obstacles=[{"name": "fixture", "type": "mesh", "file": "fixture.stl",
                                                      "xyz": [0.4, 0.2, 0.0]}])
    (cells / "cell.yaml").write_text(yaml.safe_dump(source))
    scene = load_scene(cells / "cell.yaml")
    editor = _editor(qtbot, scene, cells)
    assert editor.scene().digest == scene.digest  # nothing edited: the same scene, not "edited"
    saved = editor.source(tmp_path / "ws" / "scenes")
    assert saved["obstacles"][0]["file"] == "../../cells/fixture.stl"
    assert editor.source()["obstacles"][0]["file"] == "fixture.stl"


def test_the_tools_centre_point_is_edited_and_only_it_changes(qtbot) -> None:
    scene = default_scene()
    editor = _editor(qtbot, scene)
    before = editor.source()["tool"]
    old = scene.flange_T_tcp[:3, 3].copy()
    np.testing.assert_allclose([s.value() for s in editor.tcp_spins], old, atol=1e-4)  # shown as the file has it
    editor.tcp_spins[2].setValue(0.25)  # a longer tool
    edited = editor.scene()
    np.testing.assert_allclose(edited.flange_T_tcp[:3, 3], [old[0], old[1], 0.25], atol=1e-9)
    np.testing.assert_allclose(edited.flange_T_tcp[:3, :3], scene.flange_T_tcp[:3, :3])  # its orientation kept
    tool = editor.source()["tool"]
    assert tool["shapes"] == before["shapes"] and tool["name"] == before["name"]
    assert edited.digest != scene.digest  # every check made before is void


def test_a_sprung_surface_keeps_its_spring_when_moved(qtbot) -> None:
    from kinteach_gui.core.resources import resource_path

    editor = _editor(qtbot, load_scene(resource_path("scenes", "wipe.yaml")))
    editor.obstacle_list.setCurrentRow(0)
    assert editor.obstacle_kind.text() == "box, on a 2000 N/m spring"
    editor.place_spins[2].setValue(0.1)  # raised: still on its spring
    plate = editor.scene().obstacles[0]
    assert plate.spring is not None and plate.spring.stiffness == 2000.0 and plate.parent_T_shape[2, 3] == 0.1
