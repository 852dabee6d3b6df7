"""The workspace library: scanning with damaged files, trash with undo, rename, duplicate, versions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter
from kinteach_gui.storage.workspace import EntryKind, Workspace, validate_name
from tests.storage.helpers import UR
from tests.storage.test_motion_files import motion


def record(workspace: Workspace, name: str, n: int = 50) -> Path:
    with RecordingWriter(workspace.new_recording_path(name), RecordingInfo("ur5", UR, 500.0)) as writer:
        for i in range(n):
            writer.write_sample(i * 2_000_000, np.full(6, i * 0.01))
    return workspace.recordings / name


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def workspace(tmp_path: Path) -> Workspace:
    return Workspace(tmp_path / "ws")


def test_a_new_workspace_has_its_folders(workspace: Workspace) -> None:
    assert sorted(p.name for p in workspace.root.iterdir()) == ["motions", "recordings", "scenes", "trash"]
    assert workspace.scan() == []


def test_damaged_files_are_listed_with_the_reason_and_the_rest_loads(workspace: Workspace) -> None:
    record(workspace, "good")
    (workspace.recordings / "noise.bag").write_bytes(b"\x00\xff" * 500)
    (workspace.recordings / "notes.txt").write_text("hello")
    (workspace.motions / "evil.yaml").write_text("!!python/object/apply:os.system ['true']\n")
    (workspace.motions / "half.yaml").write_text("schema_version: 1\nkind: kinteach-motion\n")
    (workspace.scenes / "cell.yaml").write_text("schema_version: 1\ntable: {size: [1, 1]}\n")
    (workspace.scenes / "broken.yaml").write_text("table: [\n")
    workspace.save_motion_version(motion())
    entries = {(e.kind, e.name): e for e in workspace.scan()}
    assert entries[(EntryKind.RECORDING, "good")].damaged is None
    assert entries[(EntryKind.RECORDING, "good")].summary["topics"]["/joint_states"] == 50
    assert "is not a readable ROS bag" in entries[(EntryKind.RECORDING, "noise")].damaged
    assert "expected a bag folder, .bag, .mcap, .db3 or .csv" in entries[(EntryKind.RECORDING, "notes")].damaged
    assert "a tag that is not allowed" in entries[(EntryKind.MOTION, "evil")].damaged
    assert "missing key" in entries[(EntryKind.MOTION, "half")].damaged
    assert entries[(EntryKind.MOTION, "pick")].damaged is None
    assert entries[(EntryKind.SCENE, "cell")].damaged is None
    assert entries[(EntryKind.SCENE, "broken")].damaged


def test_delete_goes_to_the_trash_and_can_be_undone(workspace: Workspace) -> None:
    path = record(workspace, "demo")
    before = snapshot(path)
    item = workspace.delete(path)
    assert not path.exists() and item.path.parent == workspace.trash
    assert [i.original for i in workspace.trash_items()] == [path]
    assert workspace.restore(workspace.trash_items()[0]) == path
    assert snapshot(path) == before
    assert workspace.trash_items() == []


def test_restore_refuses_to_overwrite(workspace: Workspace) -> None:
    path = record(workspace, "demo")
    item = workspace.delete(path)
    record(workspace, "demo")
    with pytest.raises(InputError, match="an item of that name exists again"):
        workspace.restore(item)
    assert item.path.exists()


def test_rename_and_duplicate_keep_bags_readable(workspace: Workspace) -> None:
    path = record(workspace, "demo")
    copy = workspace.duplicate(path)
    assert copy.name == "demo copy" and workspace.duplicate(path).name == "demo copy 2"
    renamed = workspace.rename(copy, "second try")
    assert (renamed / "second try.db3").exists() and not copy.exists()
    np.testing.assert_array_equal(load_demonstration(renamed).positions, load_demonstration(path).positions)
    with pytest.raises(InputError, match="already exists"):
        workspace.rename(renamed, "demo")
    with pytest.raises(InputError, match="is not an item of the workspace"):
        workspace.rename(Path("/etc/hostname"), "x")


@pytest.mark.parametrize("name", ["demo.bag", "demo.mcap", "demo.db3", "demo.csv"])
def test_a_recording_named_like_a_file_format_is_a_recording(workspace: Workspace, name: str) -> None:
    """rosbags takes a folder named ``*.bag`` for a ROS 1 file; such a name still reads as the ROS 2 bag it is."""
    path = record(workspace, name)
    entry = next(e for e in workspace.scan() if e.path == path)
    assert entry.damaged is None and entry.summary["topics"]["/joint_states"] == 50
    assert len(load_demonstration(path, UR).times) == 50


@pytest.mark.parametrize("name", ["", "  ", "../escape", "a/b", ".hidden", "tab\there", "x" * 101])
def test_names_are_checked(name: str) -> None:
    with pytest.raises(InputError):
        validate_name(name)


def test_motion_versions_chain(workspace: Workspace) -> None:
    first = workspace.save_motion_version(motion())
    second = workspace.save_motion_version(motion(parent_version=1))
    assert (first.name, second.name) == ("v001.yaml", "v002.yaml")
    entries = [e for e in workspace.scan() if e.kind is EntryKind.MOTION]
    assert [e.summary["version"] for e in entries] == [1, 2]
    with pytest.raises(InputError, match="has no version 9 to refine; versions: \\[1, 2\\]"):
        workspace.save_motion_version(motion(parent_version=9, version=10))


def test_a_workspace_path_that_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is a file; expected a folder"):
        Workspace(tmp_path / "file")


def test_a_scan_just_before_an_import_is_renamed_leaves_the_finished_import_alone(workspace: Workspace, monkeypatch) -> None:
    import kinteach_gui.storage.recording as recording

    demo = load_demonstration(Path(__file__).parents[1] / "fuzz" / "corpus" / "csv" / "valid.csv")
    rename = recording.rename_bag
    said: list[str] = []

    def scan_then_rename(source, target, folder=None):
        other = Workspace(workspace.root)  # another window scanning in the gap between finishing and naming
        other.scan()
        said.extend(other.recovered)
        return rename(source, target, folder)

    monkeypatch.setattr(recording, "rename_bag", scan_then_rename)
    recording.write_recording(demo, workspace.recordings / "demo", "ur5")
    assert said == [] and not list(workspace.trash.iterdir())
    assert len(load_demonstration(workspace.recordings / "demo").times) == len(demo.times)


def test_the_longest_name_can_be_duplicated_deleted_and_restored(workspace: Workspace) -> None:
    name = "é" * 100  # 100 characters, 200 bytes: the longest name allowed
    path = record(workspace, name)
    copy = workspace.duplicate(path)
    assert validate_name(copy.name) == copy.name and len(copy.name.encode()) <= 200
    item = workspace.delete(path)
    assert [i.original for i in workspace.trash_items()] == [path]
    assert workspace.restore(item) == path and len(load_demonstration(path).times) == 50
