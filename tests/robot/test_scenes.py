"""Scene files: the schema, the default cell, and clear messages for everything malformed or hostile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.robot.scene import default_scene, load_scene

FULL = """\
schema_version: 1
name: Cell 2
robot_base: {xyz: [0.1, 0, 0], rpy: [0, 0, 0.5]}
table: {size: [1.2, 0.8], thickness: 0.08, center: [0.1, 0], top: 0.0}
tool:
  name: pen
  tcp: {xyz: [0, 0, 0.12]}
  shapes:
    - {name: pen, type: cylinder, radius: 0.01, length: 0.12, xyz: [0, 0, 0.06]}
obstacles:
  - {name: bin, type: box, size: [0.3, 0.2, 0.15], xyz: [0.4, 0.2, 0.075]}
  - {name: post, type: cylinder, radius: 0.03, length: 0.5, xyz: [-0.3, 0.3, 0.25]}
  - {name: ball, type: sphere, radius: 0.05, xyz: [0, -0.3, 0.3]}
  - {name: fixture, type: mesh, file: fixture.stl, scale: 0.5, xyz: [0.2, -0.2, 0.0]}
workspace: {type: box, min: [-0.6, -0.6, 0.0], max: [0.6, 0.6, 0.8]}
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_default_scene_is_the_thesis_cell() -> None:
    scene = default_scene()
    assert scene.table.size == (1.0, 1.0, 0.1)
    assert scene.table.parent_T_shape[2, 3] == pytest.approx(-0.05)  # top face at z = 0, under the base
    assert [s.name for s in scene.tool_shapes] == ["gripper_body", "gripper_fingers"]
    assert scene.flange_T_tcp[2, 3] == pytest.approx(0.15)
    assert scene.obstacles == () and scene.workspace is None


def test_every_shape_and_workspace_kind_reads(tmp_path: Path) -> None:
    (tmp_path / "fixture.stl").write_bytes(resource_path("robots", "ur5", "collision", "wrist_3_link.stl").read_bytes())
    scene = load_scene(write(tmp_path, FULL))
    assert [s.type for s in scene.obstacles] == ["box", "cylinder", "sphere", "mesh"]
    mesh = scene.obstacles[3]
    assert np.max(np.abs(mesh.vertices)) < 0.06  # scaled by 0.5
    assert scene.workspace.type == "box"
    assert scene.workspace.margin(np.array([[0.0, 0.0, 0.4], [0.7, 0.0, 0.4]])).tolist() == pytest.approx([0.4, -0.1])
    assert scene.world_T_base[0, 3] == pytest.approx(0.1)
    assert scene.tool_name == "pen"


def test_the_digest_follows_content_not_formatting(tmp_path: Path) -> None:
    a = load_scene(write(tmp_path, "schema_version: 1\ntable: {size: [1, 1]}\n", "a.yaml"))
    b = load_scene(write(tmp_path, "# same\nschema_version: 1\ntable:\n  size: [1, 1]\n", "b.yaml"))
    c = load_scene(write(tmp_path, "schema_version: 1\ntable: {size: [1, 1.1]}\n", "c.yaml"))
    assert a.digest == b.digest != c.digest


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("schema_version: 2\ntable: {size: [1, 1]}\n", "schema_version: version 2 is not supported"),
        ("table: {size: [1, 1]}\n", "missing key 'schema_version'"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nobstacle: []\n", "unknown key 'obstacle'; valid keys:"),
        ("schema_version: 1\ntable: {size: [1, .nan]}\n", "table.size[1]: expected a finite number"),
        ("schema_version: 1\ntable: {size: [1, 'wide']}\n", "table.size[1]: expected a number, got 'wide'"),
        ("schema_version: 1\ntable: {size: [1, 1], thickness: 0.01}\n", "0.01 m is too thin; use at least 0.05 m"),
        ("schema_version: 1\ntable: {size: [1, -1]}\n", "expected a positive length"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nobstacles: [{type: cone, xyz: [0, 0, 0]}]\n",
         "obstacles[0].type: unknown shape type 'cone'; valid: box, cylinder, sphere, mesh"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nobstacles: [{type: box}]\n", "obstacles[0]: missing key 'size'"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nobstacles: [{name: table, type: sphere, radius: 1}]\n",
         "the name 'table' is used twice"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nobstacles: [{type: mesh, file: none.stl}]\n",
         "obstacles[0].file: mesh"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nworkspace: {type: box, min: [0, 0, 0], max: [1, -1, 1]}\n",
         "must be below max"),
        ("schema_version: 1\ntable: {size: [1, 1]}\nworkspace: {type: cube}\n", "expected 'sphere' (center, radius) or 'box'"),
        ("- just\n- a list\n", "top level: expected a mapping"),
        ("schema_version: 1\ntable: [unclosed\n", "not valid YAML"),
        ("!!python/object/apply:os.system ['echo owned']\n", "a tag that is not allowed"),
    ],
)
def test_bad_scenes_say_what_and_where(tmp_path: Path, text: str, problem: str) -> None:
    with pytest.raises(InputError) as error:
        load_scene(write(tmp_path, text))
    assert problem in str(error.value)
    assert str(tmp_path / "scene.yaml") in str(error.value)


def test_a_truncated_mesh_is_refused(tmp_path: Path) -> None:
    stl = resource_path("robots", "ur5", "collision", "wrist_3_link.stl").read_bytes()
    (tmp_path / "fixture.stl").write_bytes(stl[:300])
    text = "schema_version: 1\ntable: {size: [1, 1]}\nobstacles: [{type: mesh, file: fixture.stl}]\n"
    with pytest.raises(InputError, match="binary STL truncated"):
        load_scene(write(tmp_path, text))


def test_a_missing_scene_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        load_scene(tmp_path / "nothing.yaml")
