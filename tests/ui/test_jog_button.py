"""A jog button: a click is one step, a hold moves until let go, a press dragged off the button is no step."""

from __future__ import annotations

from PySide6.QtCore import QPoint, Qt

from kinteach_gui.ui.move_tab import HOLD_MS, JogButton


def _button(qtbot) -> tuple[JogButton, list[str]]:
    calls: list[str] = []
    button = JogButton("+", lambda: calls.append("step"), lambda: calls.append("hold"), lambda: calls.append("let go"))
    qtbot.addWidget(button)
    button.resize(44, 30)
    button.show()
    return button, calls


def test_a_click_is_one_step(qtbot) -> None:
    button, calls = _button(qtbot)
    qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    qtbot.wait(HOLD_MS + 100)
    assert calls == ["step"]


def test_a_hold_moves_until_let_go_and_is_no_extra_step(qtbot) -> None:
    button, calls = _button(qtbot)
    qtbot.mousePress(button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: calls == ["hold"], timeout=3000)
    qtbot.mouseRelease(button, Qt.MouseButton.LeftButton)
    assert calls == ["hold", "let go"]
    qtbot.mouseClick(button, Qt.MouseButton.LeftButton)  # the next click is a step again
    assert calls == ["hold", "let go", "step"]


def test_a_press_let_go_off_the_button_is_no_step(qtbot) -> None:
    button, calls = _button(qtbot)
    qtbot.mousePress(button, Qt.MouseButton.LeftButton)
    qtbot.mouseMove(button, QPoint(200, 200))
    qtbot.mouseRelease(button, Qt.MouseButton.LeftButton, pos=QPoint(200, 200))
    qtbot.wait(HOLD_MS + 100)
    assert "step" not in calls


def test_a_hold_dragged_off_and_back_then_let_go_is_no_step(qtbot) -> None:
    button, calls = _button(qtbot)
    qtbot.mousePress(button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: calls == ["hold"], timeout=3000)
    qtbot.mouseMove(button, QPoint(200, 200))  # off: the hold is let go
    qtbot.mouseMove(button, QPoint(20, 15))  # back on before letting go
    qtbot.mouseRelease(button, Qt.MouseButton.LeftButton, pos=QPoint(20, 15))
    qtbot.wait(50)
    assert calls[:2] == ["hold", "let go"] and "step" not in calls
