"""The workbench at 1280×720 and 1280×800: every field and button keeps its height (the column scrolls)."""

from __future__ import annotations

import pytest
from PySide6.QtWidgets import QAbstractButton, QAbstractSpinBox, QComboBox, QLineEdit

from tests.ui.workflow import App


@pytest.mark.parametrize("size", [(1280, 720), (1280, 800)])
def test_no_control_is_squashed_on_a_small_screen(app: App, size: tuple[int, int]) -> None:
    """At 1280×720 the Record tab's Name field, Countdown and Start button were ~8 px high."""
    window = app.window
    window.resize(*size)
    squashed = []
    for tab in (app.record, app.learn, app.execute, app.controller.refine_tab, app.move, app.library, app.cell):
        window.tabs.setCurrentWidget(tab)
        app.qtbot.wait(50)
        controls = [w for kind in (QLineEdit, QAbstractButton, QComboBox, QAbstractSpinBox) for w in tab.findChildren(kind)
                    if not w.objectName().startswith("qt_")]  # not Qt's own parts (a spin box's line edit)
        for widget in controls:
            if widget.isVisibleTo(tab) and widget.height() < widget.minimumSizeHint().height():
                squashed.append(f"{type(tab).__name__}: {type(widget).__name__} {widget.objectName() or ''} "
                                f"{widget.height()} px < {widget.minimumSizeHint().height()} px")
    assert not squashed, squashed


def test_every_input_says_what_it_takes(app: App) -> None:
    """Tooltips on every editable field and choice of the workflow tabs (with units where there are any)."""
    silent = []
    for tab in (app.record, app.learn, app.execute, app.controller.refine_tab, app.move, app.library, app.cell):
        for widget in [w for kind in (QLineEdit, QAbstractSpinBox, QComboBox) for w in tab.findChildren(kind)]:
            if widget.objectName().startswith("qt_") or not widget.isVisibleTo(tab):
                continue
            owner = widget.parentWidget()
            if not (widget.toolTip() or (owner is not None and owner.toolTip())):
                silent.append(f"{type(tab).__name__}: {type(widget).__name__} {widget.objectName()}")
    assert not silent, "\n".join(silent)
