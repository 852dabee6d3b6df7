"""The motion library's own operations: rename a motion with all its versions, import and export a version."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.motion_file import load_motion, save_motion
from kinteach_gui.storage.workspace import EntryKind, Workspace
from tests.storage.test_motion_files import motion


@pytest.fixture
def workspace(tmp_path: Path) -> Workspace:
    made = Workspace(tmp_path / "ws")
    made.save_motion_version(motion(name="pick"))
    made.save_motion_version(motion(name="pick", parent_version=1, notes="refined", weights=np.ones((6, 50))))
    return made


def test_a_renamed_motion_keeps_every_version_under_its_new_name(workspace: Workspace) -> None:
    folder = workspace.rename_motion("pick", "pick from tray")
    assert folder == workspace.motions / "pick from tray" and not (workspace.motions / "pick").exists()
    versions = [load_motion(p) for p in workspace.motion_versions("pick from tray")]
    assert [(m.name, m.version, m.parent_version) for m in versions] == [("pick from tray", 1, None), ("pick from tray", 2, 1)]
    names = {e.name for e in workspace.scan() if e.kind is EntryKind.MOTION}
    assert names == {"pick from tray"}
    workspace.save_motion_version(motion(name="other"))
    with pytest.raises(InputError, match="exists already"):
        workspace.rename_motion("other", "pick from tray")
    with pytest.raises(InputError, match="no motion 'gone'"):
        workspace.rename_motion("gone", "x")
    with pytest.raises(InputError):
        workspace.rename_motion("pick from tray", "../escape")


def test_the_library_lists_each_versions_parent_and_origin(workspace: Workspace) -> None:
    entries = sorted((e for e in workspace.scan() if e.kind is EntryKind.MOTION), key=lambda e: e.summary["version"])
    assert [(e.summary["version"], e.summary["parent_version"]) for e in entries] == [(1, None), (2, 1)]
    assert entries[0].summary["source"] == "pick" and entries[0].summary["formulation"] == "joint"
    assert entries[1].summary["notes"] == "refined" and entries[1].summary["created"]


def test_export_then_import_adds_a_version_without_its_history(workspace: Workspace, tmp_path: Path) -> None:
    exported = workspace.export_motion(workspace.motion_versions("pick")[1], tmp_path / "out" / "pick.yaml")
    assert exported.read_bytes() == workspace.motion_versions("pick")[1].read_bytes()
    elsewhere = load_motion(workspace.import_motion(exported, "place"))
    assert (elsewhere.name, elsewhere.version, elsewhere.parent_version) == ("place", 1, None)
    assert "imported from pick.yaml" in elsewhere.notes
    with pytest.raises(InputError, match="same motion as pick v002; nothing imported"):
        workspace.import_motion(exported)  # back where it came from: it is there already
    changed = save_motion(motion(weights=np.full((6, 50), 3.0)), tmp_path / "changed.yaml")
    assert workspace.import_motion(changed).name == "v003.yaml"
    with pytest.raises(InputError, match="inside the workspace"):
        workspace.export_motion(workspace.motion_versions("pick")[0], workspace.motions / "pick" / "v002.yaml")
    assert load_motion(workspace.motion_versions("pick")[1]).version == 2  # not overwritten by v001


def test_another_robots_motion_is_not_merged_into_one_of_the_same_name(workspace: Workspace, tmp_path: Path) -> None:
    panda = save_motion(motion(robot="panda", weights=np.zeros((6, 50))), tmp_path / "panda pick.yaml")
    with pytest.raises(InputError, match="for the ur5; this file is for the panda: import it under another name"):
        workspace.import_motion(panda)
    assert load_motion(workspace.import_motion(panda, "panda pick")).robot == "panda"


def test_a_rename_with_a_damaged_version_moves_nothing(workspace: Workspace) -> None:
    (workspace.motions / "pick" / "v003.yaml").write_text("weights: [1, 2\n")
    with pytest.raises(InputError, match="v003.yaml is damaged .*delete it"):
        workspace.rename_motion("pick", "place")
    assert (workspace.motions / "pick").is_dir() and not (workspace.motions / "place").exists()


def test_a_deleted_version_keeps_its_number_and_is_not_restored_into_a_renamed_motion(workspace: Workspace) -> None:
    trashed = workspace.delete(workspace.motions / "pick" / "v002.yaml")
    assert workspace.save_motion_version(motion(name="pick", weights=np.full((6, 50), 2.0))).name == "v003.yaml"
    workspace.rename_motion("pick", "place")
    with pytest.raises(InputError, match="renamed or deleted since; the version stays in the trash"):
        workspace.restore(trashed)
    assert trashed.path.exists()


@pytest.mark.parametrize(("text", "problem"), [("!!python/object/apply:os.system [echo]\n", "tag that is not allowed"),
                                               ("name: x\n", "motion file"), ("{a: [\n", "line"), (None, "name")])
def test_a_bad_file_is_not_imported_and_says_why(workspace: Workspace, tmp_path: Path, text: str, problem: str) -> None:
    bad = tmp_path / "bad.yaml"
    if text is None:  # a motion whose name is null: it was imported as "None"
        bad.write_text(motion().to_yaml().replace("name: pick", "name: null", 1))
    else:
        bad.write_text(text)
    with pytest.raises(InputError, match=problem):
        workspace.import_motion(bad)
    assert len(workspace.motion_versions("pick")) == 2


def test_export_refuses_what_is_not_a_readable_motion_of_the_workspace(workspace: Workspace, tmp_path: Path) -> None:
    outside = save_motion(motion(), tmp_path / "outside.yaml")
    with pytest.raises(InputError, match="not an item of the workspace"):
        workspace.export_motion(outside, tmp_path / "copy.yaml")
    damaged = workspace.motions / "pick" / "v002.yaml"
    damaged.write_text("weights: [1, 2\n")
    with pytest.raises(InputError):
        workspace.export_motion(damaged, tmp_path / "copy.yaml")
    assert not (tmp_path / "copy.yaml").exists()
