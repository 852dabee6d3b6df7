"""The cell's safety settings file: defaults when absent, a round trip, and every damage named, never defaulted."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.resources import resource_path
from kinteach_gui.engine.cell import cell_options, cell_scene
from kinteach_gui.robot.scene import default_scene
from kinteach_gui.robot.validation import ValidationOptions
from kinteach_gui.storage.cell_settings import FILE_NAME, CellSettings, read_cell_settings, write_cell_settings


def test_a_workspace_without_settings_has_the_products_defaults(tmp_path: Path) -> None:
    settings = read_cell_settings(tmp_path)
    assert settings == CellSettings() and cell_options(settings) == ValidationOptions()
    assert cell_scene(tmp_path, settings).digest == default_scene().digest


def test_settings_round_trip_and_become_the_gates_options(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "press cell.yaml").write_text(resource_path("scenes", "pen.yaml").read_text())
    stored = CellSettings(scene="press cell.yaml", clearance_m=0.012, joint_margin_rad=0.05, speed_limit=0.4)
    write_cell_settings(tmp_path, stored)
    read = read_cell_settings(tmp_path)
    assert read == stored
    options = cell_options(read)
    assert (options.clearance_m, options.joint_margin_rad, options.speed_limit) == (0.012, 0.05, 0.4)
    assert cell_scene(tmp_path, read).name == "Pen on a 1 x 1 m table"


@pytest.mark.parametrize(("text", "problem"), [
    ("schema_version: 1\nclearance_m: 0.5\n", r"clearance_m must be a number from 0.001 to 0.1, got 0.5"),
    ("schema_version: 1\nclearance_m: five\n", r"clearance_m must be a number from 0.001 to 0.1, got 'five'"),
    ("schema_version: 1\nspeed_limit: .nan\n", r"speed_limit must be a number from 0.05 to 1"),
    ("schema_version: 1\nspeed_limit: true\n", r"speed_limit must be a number"),
    ("schema_version: 1\njoint_margin_rad: -0.1\n", r"joint_margin_rad must be a number from 0 to 0.35"),
    ("schema_version: 1\nclearence_m: 0.01\n", r"unknown key 'clearence_m'; valid keys: clearance_m, joint_margin_rad"),
    ("schema_version: 2\n", r"schema_version 2 is not supported"),
    ("clearance_m: 0.01\n", r"schema_version None is not supported"),
    ("- 1\n- 2\n", r"expected a mapping"),
    ("schema_version: 1\nscene: ../../etc/passwd.yaml\n", r"a file name in the workspace's scenes/ folder"),
    ("schema_version: 1\nscene: notes.txt\n", r"ending in .yaml"),
    ("schema_version: 1\ntable: {size: [1, 1]}\n", r"this is a scene file, not the cell's safety settings"),
    ("schema_version: true\n", r"schema_version True is not supported"),
    ("schema_version: 1\nscene: \"a\\0b.yaml\"\n", r"a file name in the workspace's scenes/ folder"),
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
     "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
     "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n", r"values"),
    ("schema_version: !!python/object/apply:os.system [echo hi]\n", r"python"),
])
def test_a_damaged_file_is_named_with_what_is_wrong_never_replaced_by_defaults(tmp_path: Path, text: str,
                                                                               problem: str) -> None:
    (tmp_path / FILE_NAME).write_text(text)
    with pytest.raises(InputError, match=problem) as raised:
        read_cell_settings(tmp_path)
    assert str(tmp_path / FILE_NAME) in str(raised.value)
    assert (tmp_path / FILE_NAME).read_text() == text  # untouched


def test_a_scene_the_settings_name_that_is_gone_is_said_so(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"name the scene 'gone.yaml', which is not in .*scenes; put it back"):
        cell_scene(tmp_path, CellSettings(scene="gone.yaml"))


def test_only_what_was_set_is_written(tmp_path: Path) -> None:
    write_cell_settings(tmp_path, CellSettings(speed_limit=0.5))
    text = (tmp_path / FILE_NAME).read_text()
    assert "speed_limit: 0.5" in text and "clearance_m" not in text and "scene:" not in text
    assert cell_options(read_cell_settings(tmp_path)) == ValidationOptions(speed_limit=0.5)
