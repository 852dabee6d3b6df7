"""The Move tab on the real-time simulation: jog by click and by holding, named positions, the cell reset,
and the way out of the dead end after a green check (the arm too close to the table to approach anything)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PySide6.QtCore import Qt

from kinteach_gui.engine.states import EngineState
from kinteach_gui.robot.kinematics import IKSolver
from kinteach_gui.robot.validation import PlanValidator
from kinteach_gui.ui.move_tab import HOLD_MS
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


def _button(app: App, name: str):
    from kinteach_gui.ui.move_tab import JogButton

    button = app.move.findChild(JogButton, name)
    assert button is not None, name
    return button


def _settled(app: App, timeout_s: float = 30.0) -> None:
    app.wait(lambda: not app.move.busy and app.engine.status.state is EngineState.IDLE, timeout_s)


def _tcp(app: App, q: np.ndarray) -> np.ndarray:
    s = app.controller.session
    return IKSolver(s.model, s.scene.flange_T_tcp, s.scene.world_T_base).tcp_pose(q)


def test_a_click_on_a_joint_button_turns_that_joint_one_step(app: App) -> None:
    app.window.tabs.setCurrentWidget(app.move)
    app.hold_still()
    q0 = app.engine.status.q.copy()
    app.move.joint_step.setCurrentIndex(app.move.joint_step.findText("5°"))
    app.qtbot.mouseClick(_button(app, "jogJoint0Plus"), Qt.MouseButton.LeftButton)
    app.wait(lambda: "Done" in app.move.move_label.text(), 30)
    _settled(app)
    moved = np.degrees(app.engine.status.q - q0)
    assert abs(moved[0] - 5.0) < 0.6 and np.abs(moved[1:]).max() < 0.6
    app.wait(lambda: app.move.joint_values[0].text().strip() == f"{np.degrees(app.engine.status.q[0]):8.2f}°".strip())


def test_holding_a_tool_button_moves_until_it_is_let_go(app: App) -> None:
    app.window.tabs.setCurrentWidget(app.move)
    app.hold_still()
    q0 = app.engine.status.q.copy()
    button = _button(app, "jogToolzPlus")
    app.qtbot.mousePress(button, Qt.MouseButton.LeftButton)
    app.wait(lambda: app.engine.status.state is EngineState.EXECUTING, 30)
    app.qtbot.wait(HOLD_MS + 300)
    assert button.isEnabled()  # the held button stays enabled, so its release is seen
    app.qtbot.mouseRelease(button, Qt.MouseButton.LeftButton)
    app.wait(lambda: "Stopped where you let go" in app.move.move_label.text(), 30)
    _settled(app)
    rise = _tcp(app, app.engine.status.q)[2, 3] - _tcp(app, q0)[2, 3]
    assert 0.005 < rise < 0.25  # it moved up, and stopped well before the held jog's 0.3 m
    held = app.engine.status.q.copy()
    app.qtbot.wait(300)
    assert np.abs(app.engine.status.q - held).max() < 2e-3  # at rest where it was let go
    assert not app.engine.status.faults


def test_a_named_position_is_saved_reached_and_deleted(app: App, tmp_path: Path) -> None:
    move = app.move
    app.window.tabs.setCurrentWidget(move)
    app.hold_still()
    saved = app.engine.status.q.copy()
    move.position_name.setText("above the tray")
    move.save_button.click()
    assert move.positions.findData("above the tray") >= 0
    stored = yaml.safe_load((app.controller.session.workspace.root / "positions.yaml").read_text())
    assert np.allclose(stored[app.controller.session.model.id]["above the tray"], saved)
    move.position_name.setText("home")  # the robot's own: refused, in red, nothing stored
    move.save_button.click()
    assert "own home position" in move.move_label.text() and "b3261e" in move.move_label.styleSheet()
    app.qtbot.mouseClick(_button(app, "jogJoint1Minus"), Qt.MouseButton.LeftButton)
    app.wait(lambda: "Done" in move.move_label.text(), 30)
    _settled(app)
    assert np.abs(app.engine.status.q - saved).max() > 0.05
    move.positions.setCurrentIndex(move.positions.findData("above the tray"))
    move.go_button.click()
    app.wait(lambda: "Done: going to above the tray" in move.move_label.text(), 60)
    _settled(app)
    assert np.abs(app.engine.status.q - saved).max() < 0.01
    move.delete_button.click()
    assert move.positions.findData("above the tray") < 0
    assert "above the tray" not in yaml.safe_load((app.controller.session.workspace.root / "positions.yaml").read_text()).get(
        app.controller.session.model.id, {})


def test_a_damaged_positions_file_is_reported_and_kept(app: App) -> None:
    path = app.controller.session.workspace.root / "positions.yaml"
    path.write_text("ur5e: {a: [1, 2, 3, 4, 5, oops]}\n")
    app.move.refresh_positions()
    assert "cannot be read" in app.move.move_label.text() and "'oops' is not a joint position" in app.move.move_label.text()
    app.move.position_name.setText("b")
    app.move.save_button.click()
    assert "Not saved" in app.move.move_label.text()
    assert path.read_text() == "ur5e: {a: [1, 2, 3, 4, 5, oops]}\n"  # what the user had is not overwritten


def test_the_arm_too_close_to_the_table_is_jogged_clear_and_the_cell_reset(app: App) -> None:
    """The dead end of the review: the gripper 3 mm from the table refused every move; now a jog away passes,
    a jog further in is refused with the reason, and the simulation can start over at home."""
    s = app.controller.session
    app.window.tabs.setCurrentWidget(app.move)
    app.hold_still()
    ik, validator = IKSolver(s.model, s.scene.flange_T_tcp, s.scene.world_T_base), PlanValidator(s.model, s.scene)
    start = ik.tcp_pose(s.model.home)
    low, high = 0.0, 0.6
    for _ in range(40):  # lower the tool straight down until the fingers are 3 mm above the table
        middle = (low + high) / 2
        target = start.copy()
        target[2, 3] -= middle
        q = ik.solve(target, s.model.home).q
        low, high = (middle, high) if validator.clearance_at(q)[0] > 0.003 else (low, middle)
    target = start.copy()
    target[2, 3] -= low
    near = ik.solve(target, s.model.home).q
    assert 0.002 < validator.clearance_at(near)[0] < 0.005
    app.engine.reset_cell(near)
    app.wait(lambda: np.abs(app.engine.status.q - near).max() < 1e-6)
    app.move.position_name.setText("too close")
    app.move.save_button.click()  # saved, with a warning: Go there would refuse it
    assert "closer than the 5 mm clearance" in app.move.move_label.text()
    app.move.tool_step.setCurrentIndex(app.move.tool_step.findData(1.0))
    app.qtbot.mouseClick(_button(app, "jogToolzMinus"), Qt.MouseButton.LeftButton)
    app.wait(lambda: "Not moved" in app.move.move_label.text(), 30)
    assert "may not bring them closer" in app.move.move_label.text()
    app.move.tool_step.setCurrentIndex(app.move.tool_step.findData(10.0))
    app.qtbot.mouseClick(_button(app, "jogToolzPlus"), Qt.MouseButton.LeftButton)
    app.wait(lambda: "Done" in app.move.move_label.text(), 30)
    _settled(app)
    assert validator.clearance_at(app.engine.status.q)[0] > 0.01
    app.move.reset_button.click()
    app.wait(lambda: np.abs(app.engine.status.q - s.model.home).max() < 1e-6)
    assert "reset" in app.move.move_label.text()


def test_a_jog_that_ended_before_its_id_came_back_leaves_the_tab_usable(app: App) -> None:
    """The engine's RUN_ENDED and the check's answer come from two threads; the end may come first."""
    from kinteach_gui.engine.events import EngineEvent, EventKind

    move = app.move
    app.window.tabs.setCurrentWidget(move)
    app.hold_still()
    run_id = app.engine.jog_joint(0, -0.05)
    result = app.engine.wait_for_run(run_id, 30)
    app.wait(lambda: app.engine.status.state is EngineState.IDLE)  # the run's result comes a cycle before IDLE

    class Pending:  # the tab's check job, still running when the end arrives
        running = True

    move._job, move._what = Pending(), "turning shoulder_pan_joint"
    move._on_event(EngineEvent(EventKind.RUN_ENDED, "completed", run_id=run_id, result=result))
    Pending.running = False
    move._started(run_id)
    assert not move.busy and "Done" in move.move_label.text()
    move._update_buttons()
    assert all(button.isEnabled() for button in move.jog_buttons)  # it stayed busy for good, all disabled
