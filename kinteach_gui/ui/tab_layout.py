"""The layout every workflow tab shares: a column of numbered steps left, views and plots right."""

from __future__ import annotations

from PySide6.QtCore import QEvent, QObject, Qt
from PySide6.QtWidgets import QComboBox, QFrame, QLabel, QLayout, QScrollArea, QSplitter, QVBoxLayout, QWidget

from kinteach_gui.core.errors import InputError

HINT_STYLE = "color: #5a6a75;"


def note_label(text: str = "", style: str = HINT_STYLE) -> QLabel:
    """A word-wrapped label for explanations and results."""
    label = QLabel(text)
    label.setWordWrap(True)
    label.setStyleSheet(style)
    return label


class StepsColumn(QScrollArea):
    """A tab's column of steps: it scrolls when the window is too short for it at its minimum
    height, instead of squashing fields and buttons to a few pixels (seen at 1280×720).

    Not `setWidgetResizable`: for a layout with word-wrapped labels that gives the column its
    preferred height, so it would scroll on any window; here it gets the viewport's height, or its
    minimum height for the viewport's width when that is more.
    """

    def __init__(self, inner: QWidget) -> None:
        super().__init__()
        self.setWidget(inner)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setFrameShape(QFrame.Shape.NoFrame)
        inner.installEventFilter(self)

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:  # noqa: N802 (Qt's name)
        if watched is self.widget() and event.type() == QEvent.Type.LayoutRequest:
            self._fit()
        return super().eventFilter(watched, event)

    def resizeEvent(self, event) -> None:  # noqa: N802
        super().resizeEvent(event)
        self._fit()

    def _fit(self) -> None:
        inner, width = self.widget(), self.viewport().width()
        layout = inner.layout()
        needed = layout.minimumHeightForWidth(width) if layout.hasHeightForWidth() else inner.minimumSizeHint().height()
        inner.resize(width, max(self.viewport().height(), needed))


def lay_out_tab(tab: QWidget, controls: QLayout, views: list[QWidget], sizes: list[int], width: tuple[int, int]) -> None:
    """Put ``controls`` (a column of steps, ``width`` = (min, max) pixels) left of ``views`` stacked
    in a vertical splitter with heights ``sizes``; the views take the rest of the tab."""
    left = QWidget()
    left.setLayout(controls)
    column = StepsColumn(left)
    scrollbar = column.verticalScrollBar().sizeHint().width()
    column.setMinimumWidth(width[0])
    column.setMaximumWidth(width[1] + scrollbar)
    right = QSplitter(Qt.Orientation.Vertical)
    for view in views:
        right.addWidget(view)
    right.setSizes(sizes)
    split = QSplitter(Qt.Orientation.Horizontal)
    split.addWidget(column)
    split.addWidget(right)
    split.setStretchFactor(1, 1)
    outer = QVBoxLayout(tab)
    outer.setContentsMargins(6, 6, 6, 6)
    outer.addWidget(split)


def refill_combo(combo: QComboBox, items: list[tuple[str, str]]) -> bool:
    """Replace the (label, data) items, keeping the current one if it is still there (else the last).

    No signal fires while refilling; returns True when the current item changed, so the caller
    reacts once.
    """
    current = combo.currentData()
    combo.blockSignals(True)
    combo.clear()
    for label, data in items:
        combo.addItem(label, data)
    index = combo.findData(current)
    combo.setCurrentIndex(index if index >= 0 else combo.count() - 1)
    combo.blockSignals(False)
    return combo.currentData() != current


def select_data(combo: QComboBox, data: str, what: str) -> None:
    """Make the item whose data is ``data`` current; raises `InputError` naming ``what`` when it is absent."""
    index = combo.findData(data)
    if index < 0:
        raise InputError(f"{what} is not in the list")
    combo.setCurrentIndex(index)
