"""The desktop workflow end to end on the simulated robot: record → learn → check → execute."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from kinteach_gui.core.errors import EngineRefused, ValidationFailed
from kinteach_gui.engine.engine import START_TOLERANCE
from kinteach_gui.engine.states import EngineState
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


def _learned(app: App, recording: Path) -> Path:
    path = app.learn_motion(recording, "pick")
    app.hold_still()
    app.window.tabs.setCurrentWidget(app.execute)
    app.execute.select_motion(path)
    return path


@pytest.fixture
def motion(app: App) -> Path:
    """A motion learned from the scripted demonstration (imported: its recording is tested below)."""
    return _learned(app, app.import_demo("pick"))


def test_record_learn_check_execute_reaches_the_goal(app: App) -> None:
    _learned(app, app.record_demo("pick"))  # recorded through the Record tab, in real time
    execute = app.execute
    goal = execute.goal.joints()
    goal[0] += 0.3
    execute.goal.set_joints(goal)
    execute.speed.setValue(1.0)
    assert not execute.can_execute  # nothing checked yet
    app.check()
    assert execute.checked is not None and execute.checked.report.ok, execute.verdict.text()
    assert "Safe" in execute.verdict.text() and "Closest approach" in execute.verdict.text()
    assert execute.can_execute
    execute.execute_button.click()
    app.wait(lambda: "Last run" in execute.run_label.text(), timeout_s=90)
    assert "Last run completed" in execute.run_label.text(), execute.run_label.text()
    q = app.engine.status.q
    assert np.max(np.abs(q - goal)) < 0.01  # the robot is at the new goal
    assert app.engine.last_result.completed and app.engine.last_result.max_tracking_error < 0.02
    assert not execute.can_execute  # a plan runs once per check
    app.check()  # a new check: the last run's result is not this plan's (it used to stay under the verdict)
    assert execute.run_label.text() == "" and execute.progress.value() == 0


def test_a_goal_inside_the_table_fails_the_check_and_is_shown(app: App, motion: Path) -> None:
    execute = app.execute
    pose = execute.goal.pose()
    pose[2] = -0.05  # 5 cm into the table top
    execute.goal.mode.setCurrentIndex(1)
    execute.goal.field.setText(", ".join(f"{v:.5f}" for v in pose))
    app.check()
    report = execute.checked.report
    assert not report.ok and report.first_violation.kind.value == "scene_collision"
    assert "table" in execute.verdict.text() and "Not safe" in execute.verdict.text()
    assert not execute.can_execute and not execute.execute_button.isEnabled()
    assert len(execute.view.markers) == 1  # marked in the 3D view ...
    assert execute.violation_line.isVisible()  # ... and on the plot, at the violation's time
    assert execute.violation_line.value() == pytest.approx(report.first_violation.time)
    assert report.certificate is None and execute.checked.verdict.certified is None  # a failing check certifies nothing
    with pytest.raises(ValidationFailed, match="not checked"):  # ... so the engine's gate refuses the plan too
        app.engine.execute(execute.checked.plan)


def test_editing_the_goal_after_a_pass_disables_execute(app: App, motion: Path) -> None:
    execute = app.execute
    app.check()
    assert execute.can_execute, execute.verdict.text()
    assert "plan" in execute.view.paths
    execute.goal.field.setText(execute.goal.field.text().replace(",", ", ", 1) + "1")  # one more digit at the end
    assert not execute.can_execute and execute.checked is None
    assert "Check again" in execute.verdict.text()
    assert "plan" not in execute.view.paths  # the old path used to stay drawn for the new inputs


@pytest.mark.parametrize(("text", "problem"), [("abc", "'abc' is not a number"), ("9, 0, 0, 0, 0, 0", "outside its limits")])
def test_a_bad_goal_shows_an_inline_error_and_keeps_the_plan_invalidated(app: App, motion: Path, text: str, problem: str) -> None:
    execute = app.execute
    app.check()
    assert execute.can_execute, execute.verdict.text()
    execute.goal.field.setText(text)
    assert problem in execute.goal.field.error.text() and execute.goal.field.error.isVisibleTo(execute)
    assert not execute.can_execute and execute.checked is None
    app.check()  # checking with the bad value says why and still enables nothing
    assert "Not checked" in execute.verdict.text() and problem in execute.verdict.text()
    assert not execute.can_execute


def _running_to(app: App, turn: float, speed: float) -> np.ndarray:
    """Check and execute the motion to its goal with the base turned by ``turn`` [rad], at ``speed``; returns
    once a tenth of it has run. The goal (n_joints,) [rad]."""
    execute = app.execute
    goal = execute.goal.joints()
    goal[0] += turn
    execute.goal.set_joints(goal)
    execute.speed.setValue(speed)
    app.check()
    execute.execute_button.click()
    app.wait(lambda: app.engine.status.state is EngineState.EXECUTING and app.engine.status.progress > 0.1, timeout_s=60)
    return goal


def test_stop_during_execution_halts_the_robot(app: App, motion: Path) -> None:
    execute = app.execute
    goal = _running_to(app, 0.6, 0.3)
    # What defines the plan is locked while it runs (an edit used to do nothing but ask for a check); the speed
    # is a live override (test_the_speed_changes_the_running_motion).
    assert not any(w.isEnabled() for w in (execute.goal, execute.start, execute.tau, execute.motion_combo))
    assert execute.speed.isEnabled()
    app.window.stop_action.trigger()
    app.wait(lambda: "Last run stopped" in execute.run_label.text())
    app.wait(lambda: app.engine.status.state is EngineState.IDLE, timeout_s=5)
    assert all(w.isEnabled() for w in (execute.goal, execute.start, execute.speed, execute.tau, execute.motion_combo))
    held = app.engine.status.q.copy()
    app.qtbot.wait(300)
    assert np.max(np.abs(app.engine.status.q - held)) < 5e-3  # at rest, and holding
    assert np.max(np.abs(app.engine.status.q - goal)) > 0.05  # it did not carry on to the goal
    assert not execute.can_execute


def _progress_rate(app: App, robot_seconds: float) -> float:
    """d(progress)/d(robot time) over ``robot_seconds`` of the robot's own clock (a loaded machine slows both)."""
    first = app.engine.status
    app.wait(lambda: app.engine.status.t >= first.t + robot_seconds)
    last = app.engine.status
    return (last.progress - first.progress) / (last.t - first.t)


def test_the_speed_changes_the_running_motion(app: App, motion: Path) -> None:
    execute = app.execute
    goal = _running_to(app, 0.8, 1.0)
    fast = _progress_rate(app, 0.3)
    execute.speed.setValue(0.25)  # a live override, not an edit: the check stays, the run goes on slower
    app.qtbot.wait(200)
    slow = _progress_rate(app, 0.3)
    assert 0.15 < slow / fast < 0.4, (fast, slow)
    app.wait(lambda: "Last run" in execute.run_label.text(), timeout_s=120)
    assert "Last run completed" in execute.run_label.text(), execute.run_label.text()
    assert np.max(np.abs(app.engine.status.q - goal)) < 0.01


def test_reverse_after_a_stop_backs_out_from_where_the_robot_stands(app: App) -> None:
    """A reversible motion stopped part-way: Reverse retraces from there (it used to plan from the
    path's end, which the approach would have driven the robot to first)."""
    path = app.learn_motion(app.import_demo("pick"), "pick-reversible", formulation="reversible")
    app.hold_still()
    app.window.tabs.setCurrentWidget(app.execute)
    execute = app.execute
    execute.select_motion(path)
    execute.reverse.setChecked(True)
    app.check()  # at the path's start: a retract from the end, and it says so
    assert "the retrace starts at the path's end" in execute.verdict.text(), execute.verdict.text()
    execute.reverse.setChecked(False)
    execute.speed.setValue(0.3)
    app.check()
    forward = execute.checked.plan
    execute.execute_button.click()
    app.wait(lambda: app.engine.status.state is EngineState.EXECUTING and app.engine.status.progress > 0.4, timeout_s=60)
    app.window.stop_action.trigger()
    app.wait(lambda: app.engine.status.state is EngineState.IDLE and "Last run stopped" in execute.run_label.text())
    held = app.engine.status.q.copy()
    execute.reverse.setChecked(True)
    # The stopped run's progress goes with the request: it tells the pass where the path passes twice.
    request = execute.request()
    assert request.retrace_progress is not None and 0.4 <= request.retrace_progress < 0.95, request.retrace_progress
    app.check()
    assert execute.can_execute, execute.verdict.text()
    back = execute.checked.plan
    verdict = execute.verdict.text().lower()
    assert "retraces the path back to the start from" in verdict and "path's end" not in verdict
    # From where the robot stands when checked (it may still settle by a fraction of a mrad after held was read).
    np.testing.assert_allclose(back.positions[0], execute.checked.q_at_check, atol=2e-3)
    np.testing.assert_allclose(back.positions[0], held, atol=2e-3)
    gaps = np.max(np.abs(back.positions[:, None, :] - forward.positions[None, ::10, :]), axis=2).min(axis=1)
    assert gaps.max() < 0.02  # on the forward path all the way back
    np.testing.assert_allclose(back.positions[-1], forward.positions[0], atol=2e-3)


def test_stop_while_idle_voids_a_passed_check(app: App, motion: Path) -> None:
    """STOP voids every certificate issued before it: the green check must be run again."""
    execute = app.execute
    app.check()
    assert execute.can_execute, execute.verdict.text()
    certified = execute.checked.verdict.certified
    app.qtbot.keyClick(execute.check_button, Qt.Key.Key_Escape)
    app.wait(lambda: not execute.can_execute)
    assert "Check again: STOP was pressed" in execute.verdict.text()
    with pytest.raises(EngineRefused, match="STOP was pressed after this plan was checked"):
        app.engine.execute(certified)
    app.check()
    assert execute.can_execute  # a new check is the explicit action that allows a run again


def test_an_engine_fault_is_shown_and_the_app_recovers_to_a_safe_state(app: App, motion: Path) -> None:
    execute = app.execute
    app.check()
    assert execute.can_execute, execute.verdict.text()
    app.engine._backend.fault("protective stop: joint 3 torque limit")  # as the robot would report it
    app.wait(lambda: app.window.fault_banner.isVisible())
    assert "protective stop: joint 3 torque limit" in app.window.fault_text.text()
    assert "acknowledge" in app.window.fault_text.text()
    assert not execute.can_execute and not app.record.record_button.isEnabled()
    app.window.acknowledge_button.click()
    # The engine's state is read directly; the tabs follow when its queued event reaches the main thread.
    app.wait(lambda: app.engine.status.state is EngineState.IDLE and not app.window.fault_banner.isVisible()
             and app.record.record_button.isEnabled())
    assert not execute.can_execute  # the old check does not survive a fault
    app.check()
    assert execute.can_execute  # and a new one works


def test_a_fault_the_live_poll_sees_first_locks_the_controls_with_the_banner(app: App, motion: Path) -> None:
    """On a loaded machine the feed's poll can see a fault before the engine's status event reaches the main thread:
    the banner and the controls a fault locks still change in the same turn of the event loop."""
    execute = app.execute
    app.check()
    assert execute.can_execute, execute.verdict.text()
    app.engine._backend.fault("protective stop: joint 3 torque limit")
    deadline = time.monotonic() + 10.0
    while not app.engine.status.faults:  # no Qt event is processed meanwhile: the status event stays queued
        assert time.monotonic() < deadline, "the engine did not take the fault"
        time.sleep(0.005)
    app.controller.session.feed.poll()
    assert app.window.fault_banner.isVisible()
    assert not execute.can_execute and not app.record.record_button.isEnabled()
    app.qtbot.wait(50)  # the queued, older status events arrive: nothing unlocks or hides the fault
    assert app.window.fault_banner.isVisible() and not execute.can_execute and not app.record.record_button.isEnabled()


def test_the_approach_to_a_distant_start_is_offered_and_checked(app: App, motion: Path) -> None:
    execute = app.execute
    start = execute.start.joints()
    start[0] += 0.25  # the robot stands 0.25 rad away from this start
    execute.start.set_joints(start)
    app.check()
    assert "moves there slowly" in execute.verdict.text()
    assert execute.execute_button.text() == "Move to the start, then execute"
    execute.execute_button.click()
    # The bar and its label say which part runs (the approach used to be called "Executing: 52 %").
    app.wait(lambda: execute.run_label.text().startswith("Moving to the start:"), timeout_s=60)
    app.wait(lambda: execute.run_label.text().startswith("Executing:"), timeout_s=60)
    app.wait(lambda: "Last run" in execute.run_label.text(), timeout_s=120)
    assert "completed" in execute.run_label.text()
    assert np.max(np.abs(app.engine.status.q - execute.goal.joints())) < 0.01
    assert START_TOLERANCE == 0.01


def test_the_next_session_opens_with_the_last_motion_goal_and_tab(qtbot, tmp_path: Path) -> None:
    from tests.ui.workflow import close_app, open_app

    workspace = tmp_path / "workspace"
    first = open_app(qtbot, workspace)
    try:
        path = _learned(first, first.import_demo("pick"))
        goal = first.execute.goal.joints()
        goal[0] += 0.2
        first.execute.goal.set_joints(goal)
        first.execute.tau.setText("7.5")
        typed_goal = first.execute.goal.field.text()
        first.window.tabs.setCurrentWidget(first.execute)
    finally:
        close_app(first)
    second = open_app(qtbot, workspace)
    try:
        execute = second.execute
        second.wait(lambda: execute.motion_combo.currentData() == str(path))
        assert second.window.tabs.currentWidget() is execute
        assert execute.goal.field.text() == typed_goal and execute.tau.text() == "7.5"
        assert execute.speed.value() == 0.5  # not restored: a motion's first run in a session is at half speed
        assert execute.checked is None and not execute.can_execute  # restored inputs still need a Check
    finally:
        close_app(second)
