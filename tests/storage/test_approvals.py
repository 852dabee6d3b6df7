"""Approved motion versions: an approval holds for the version exactly as approved, and is not a motion itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.approvals import FILE_NAME, approval, approve
from kinteach_gui.storage.motion_file import MotionFile
from kinteach_gui.storage.workspace import EntryKind, Workspace


def _version(workspace: Workspace) -> Path:
    motion = MotionFile("pick", "joint", ("a", "b"), {"K": 100.0, "D": 20.0, "n_bases": 3, "dt": 0.01},
                        np.zeros((2, 3)), np.zeros(2), np.ones(2), 2.0, robot="ur5")
    return workspace.save_motion_version(motion)


def test_an_approval_holds_while_the_version_is_what_was_approved(tmp_path: Path) -> None:
    workspace = Workspace(tmp_path)
    path = _version(workspace)
    assert approval(path) is None
    made = approve(path, "prog")
    assert approval(path) == made and made.by == "prog"
    [entry] = [e for e in workspace.scan() if e.kind is EntryKind.MOTION]  # approvals.yaml is no motion
    assert entry.path == path and entry.summary["approved"] == "prog"
    path.write_text(path.read_text().replace("notes: ''", "notes: changed"))
    assert approval(path) is None
    [entry] = [e for e in workspace.scan() if e.kind is EntryKind.MOTION]
    assert entry.summary["approved"] is None


def test_a_damaged_approvals_file_approves_nothing_and_says_why(tmp_path: Path) -> None:
    workspace = Workspace(tmp_path)
    path = _version(workspace)
    (path.parent / FILE_NAME).write_text("- not a mapping\n")
    with pytest.raises(InputError, match="expected version file"):
        approval(path)
    [entry] = [e for e in workspace.scan() if e.kind is EntryKind.MOTION]
    assert entry.damaged is None and entry.summary["approved"] is None
    with pytest.raises(InputError, match="there is no motion version"):
        approve(path.parent / "v009.yaml", "prog")
