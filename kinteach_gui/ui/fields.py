"""Text fields that check what is typed and say inline what is wrong (never keep an old value silently)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QDoubleSpinBox, QLabel, QLineEdit, QVBoxLayout, QWidget

from kinteach_gui.core.errors import InputError

ERROR_STYLE = "color: #b3261e; font-size: 9pt;"
INVALID_EDIT_STYLE = "QLineEdit { border: 1px solid #b3261e; background: #fff4f3; }"


def number_parser(label: str, low: float | None = None, high: float | None = None, whole: bool = False,
                  blank: object = ...) -> Callable[[str], object]:
    """A parser for one number in [low, high]; ``blank`` is the value of an empty field (else it is an error)."""

    def parse(text: str):
        text = text.strip()
        if not text:
            if blank is ...:
                raise InputError(f"{label}: enter a number")
            return blank
        try:
            value = float(text.replace(",", ".")) if not whole else int(text)
        except ValueError:
            kind = "a whole number" if whole else "a number"
            raise InputError(f"{label}: {text!r} is not {kind}") from None
        if not math.isfinite(value):
            raise InputError(f"{label}: must be a finite number, got {text!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise InputError(f"{label}: must be between {low:g} and {high:g}, got {value:g}")
        return value

    return parse


def vector_parser(label: str, length: int, low: np.ndarray | None = None, high: np.ndarray | None = None,
                  names: tuple[str, ...] | None = None) -> Callable[[str], np.ndarray]:
    """A parser for ``length`` comma-separated numbers, each within its [low, high]."""

    def parse(text: str) -> np.ndarray:
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        values = []
        for i, part in enumerate(parts):
            try:
                value = float(part)
            except ValueError:
                raise InputError(f"{label}: {part.strip()!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"{label}: value {i + 1} must be finite")
            values.append(value)
        if len(values) != length:
            raise InputError(f"{label}: expected {length} comma-separated numbers, got {len(values)}")
        array = np.array(values)
        if low is not None and high is not None:
            outside = np.flatnonzero((array < low) | (array > high))
            if outside.size:
                i = int(outside[0])
                name = names[i] if names else f"value {i + 1}"
                raise InputError(f"{label}: {name} = {array[i]:g} is outside its limits [{low[i]:g}, {high[i]:g}]")
        return array

    return parse


class CheckedField(QWidget):
    """A line edit with a parser and an error label under it.

    ``changed`` is emitted on every edit (valid or not); `value` raises `InputError` while the
    text is invalid, so no caller can use a stale value.
    """

    changed = Signal()

    def __init__(self, parse: Callable[[str], object], text: str = "", placeholder: str = "", parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._parse = parse
        self.edit = QLineEdit(text)
        self.edit.setPlaceholderText(placeholder)
        self.error = QLabel()
        self.error.setStyleSheet(ERROR_STYLE)
        self.error.setWordWrap(True)
        self.error.hide()
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(1)
        layout.addWidget(self.edit)
        layout.addWidget(self.error)
        self.edit.textChanged.connect(self._on_edit)

    def set_parser(self, parse: Callable[[str], object]) -> None:
        self._parse = parse
        self._on_edit()

    def setText(self, text: str) -> None:  # noqa: N802 (Qt naming)
        self.edit.setText(text)
        self._on_edit()

    def text(self) -> str:
        return self.edit.text()

    @property
    def valid(self) -> bool:
        return self.problem() is None

    def problem(self) -> str | None:
        try:
            self._parse(self.edit.text())
        except InputError as exc:
            return str(exc)
        return None

    def value(self):
        return self._parse(self.edit.text())

    def _on_edit(self, *_: object) -> None:
        problem = self.problem() if self.isEnabled() else None
        self.error.setText(problem or "")
        self.error.setVisible(problem is not None)
        self.edit.setStyleSheet(INVALID_EDIT_STYLE if problem else "")
        self.changed.emit()


def format_vector(values: np.ndarray, digits: int = 4) -> str:
    return ", ".join(f"{v:.{digits}f}" for v in np.asarray(values, dtype=float))


def number_spin(low: float, high: float, decimals: int, suffix: str, tip: str = "", step: float | None = None) -> QDoubleSpinBox:
    """A spin box for a number in [low, high] shown with ``decimals`` and a unit ``suffix``; it reports one edit per
    finished number, not one per keystroke."""
    spin = QDoubleSpinBox()
    spin.setRange(low, high)
    spin.setDecimals(decimals)
    if step is not None:
        spin.setSingleStep(step)
    spin.setSuffix(suffix)
    spin.setKeyboardTracking(False)
    spin.setToolTip(tip)
    return spin
