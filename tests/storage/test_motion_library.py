"""The motion library's own operations: rename a motion with all its versions, import and export a version."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.motion_file import load_motion, save_motion
from kinteach_gui.storage.workspace import EntryKind, Workspace
from tests.storage.test_motion_files import motion


@pytest.fixture
def workspace(tmp_path: Path) -> Workspace:
    made = Workspace(tmp_path / "ws")
    made.save_motion_version(motion(name="pick"))
    made.save_motion_version(motion(name="pick", parent_version=1, notes="refined"))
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
    imported = workspace.import_motion(exported)
    again = load_motion(imported)
    assert imported.name == "v003.yaml" and again.parent_version is None and "imported from pick.yaml" in again.notes
    elsewhere = load_motion(workspace.import_motion(exported, "place"))
    assert elsewhere.name == "place" and elsewhere.version == 1


@pytest.mark.parametrize(("text", "problem"), [("!!python/object/apply:os.system [echo]\n", "tag that is not allowed"),
                                               ("name: x\n", "motion file"), ("{a: [\n", "line")])
def test_a_bad_file_is_not_imported_and_says_why(workspace: Workspace, tmp_path: Path, text: str, problem: str) -> None:
    bad = tmp_path / "bad.yaml"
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
