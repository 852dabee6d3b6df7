"""What a session's identity may not do is locked on screen, and says who may.

The engine and the commands refuse what an identity may not do (`core.roles`); the screens
also lock those controls, so that no one is offered what would be refused. A locked widget
stays disabled whatever its tab does with it later (a tab re-enables its buttons as selections
and states change), and the tab says once, at its top, what is locked and why.
"""

from __future__ import annotations

from collections.abc import Iterable

from PySide6.QtCore import QEvent, QObject
from PySide6.QtWidgets import QBoxLayout, QLabel, QSizePolicy, QWidget

from kinteach_gui.core.errors import KinTeachError
from kinteach_gui.core.roles import Identity, Permission

BANNER_STYLE = "background: #fff4e5; color: #8a5300; padding: 4px 8px; border-radius: 4px;"


class AccessLock(QObject):
    """Keeps ``widgets`` disabled when ``identity`` may not ``permission``; shows why on ``tab``."""

    def __init__(self, identity: Identity, permission: Permission, tab: QWidget, widgets: Iterable[QWidget]) -> None:
        super().__init__(tab)
        self.locked = not identity.may(permission)
        self.widgets = [w for w in widgets if w is not None]
        if not self.locked:
            return
        self.reason = denied(identity, permission)
        for widget in self.widgets:
            widget.setEnabled(False)
            widget.setToolTip(f"Locked: {self.reason}")
            widget.installEventFilter(self)
        self.banner = QLabel(f"Locked here — {self.reason}.")
        self.banner.setObjectName("accessBanner")
        self.banner.setWordWrap(True)
        self.banner.setStyleSheet(BANNER_STYLE)
        self.banner.setSizePolicy(QSizePolicy.Policy.Preferred, QSizePolicy.Policy.Maximum)  # its text's height
        layout = tab.layout()
        if isinstance(layout, QBoxLayout):
            layout.insertWidget(0, self.banner)

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:  # noqa: N802 (Qt override)
        if event.type() == QEvent.Type.EnabledChange and isinstance(watched, QWidget) and watched.isEnabled():
            watched.setEnabled(False)
        elif event.type() == QEvent.Type.ToolTipChange and isinstance(watched, QWidget) \
                and not watched.toolTip().startswith("Locked: "):
            watched.setToolTip(f"Locked: {self.reason}")
        return False


def denied(identity: Identity, permission: Permission) -> str | None:
    """Why ``identity`` may not ``permission`` (for a slot that a shortcut or a script may reach past a locked
    button), or None."""
    try:
        identity.require(permission)
    except KinTeachError as exc:
        return str(exc)
    return None
