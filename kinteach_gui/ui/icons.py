"""The application's icon."""

from __future__ import annotations

from PySide6.QtGui import QIcon

from kinteach_gui.core.resources import resource_path


def app_icon() -> QIcon:
    """KinTeach's icon at every size the theme asks for (SVG plus a 256 px PNG)."""
    icon = QIcon(str(resource_path("icons", "kinteach.svg")))
    icon.addFile(str(resource_path("icons", "kinteach-256.png")))
    return icon
