"""Delete to the workspace's trash with one level of undo, tied to a screen's Undo button."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QPushButton

from kinteach_gui.storage.workspace import TrashItem, Workspace


class UndoableDelete:
    """`delete` moves a library item to the trash and enables ``button``; `undo` brings the last one back.

    Both raise what the workspace raises (`KinTeachError`, `OSError`): the screen says it in its words.
    """

    def __init__(self, workspace: Workspace, button: QPushButton) -> None:
        self._workspace = workspace
        self._button = button
        self._last: TrashItem | None = None
        button.setEnabled(False)

    def delete(self, path: Path) -> None:
        self._last = self._workspace.delete(path)
        self._button.setEnabled(True)

    def undo(self) -> Path | None:
        """The restored item's path; None when there is nothing to undo."""
        if self._last is None:
            return None
        restored = self._workspace.restore(self._last)
        self._last = None
        self._button.setEnabled(False)
        return restored
